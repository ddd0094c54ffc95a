"""`sngnn navigate`: a closed-loop crowd benchmark of the social costmap (issue 34).

A robot replaces one real walker of a pedestrian sequence (``obsmat.txt``:
ETH / UCY via OpenTraj), the others replayed as recorded; at the node's rate
the layer's map is made by the estimator's own code, a planner with Nav2's
reading of it plans a path, and the robot drives along it. Modules, one job
each: `episodes` (the crowd and the episode rule), `layers` (the maps),
`planner` (Nav2's costs, the shortest path), `robot` (the motion), `simulate`
(one episode), `metrics` (what is measured), `run` (all episodes, the
summary and the table), `figure` (one episode drawn). docs/navigation.md.
"""
