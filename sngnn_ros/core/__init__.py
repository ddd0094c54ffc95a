"""The model and its maths, without ROS: `scene` -> `graph` -> `model` (+ `archs`) ->
`engine` -> `costmap` (+ `adaptive`); `interactions`, `proxemics`, `resources`."""
