"""The estimator node's work without ROS: `node_config`, inputs (`pipeline`, `frames`,
`tracks`), bounded scenes (`bounds`), the network's process (`scorer`), when maps are
made (`scheduler`), the whole loop (`estimation`) and `health` (diagnostics)."""
