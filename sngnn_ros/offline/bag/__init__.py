"""`sngnn bag`: a recorded ROS 2 bag in, the node's social costmaps out, without ROS.

- `types`: the bag's message types (rosbags typestore) and the classes the adapters
  build the node's messages with;
- `source`: the bag opened, its topics checked against what the configuration reads,
  its messages in receive-time order;
- `options`: the node's parameters from ``-p NAME:=VALUE`` / ``--params FILE.yaml``,
  the topic names from ``-r OLD:=NEW``;
- `replay`: the node's work on the bag's clock (inputs, tracks, tf, timers, map times),
  its maps made by the estimator's own code (`maps`: in worker processes, ``--jobs``);
- `output`: the MCAP written (to a temporary file, renamed when complete);
- `summary`: the picture of compliance over time (``--summary``).

Needs the ``bag`` extra (rosbags, tqdm); the node never imports this package.
Design and time rules: docs/bags.md.
"""
