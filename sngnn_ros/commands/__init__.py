"""The `sngnn` subcommands, one module each (the registry is `sngnn_ros.cli.COMMANDS`).

A command module has:

- ``HELP``: its one line in ``sngnn --help``;
- ``add_arguments(parser)``: its flags, on the subparser `sngnn_ros.cli` made for it;
- ``run(args) -> int``: the handler, its exit status (2: bad input, named on stderr).

It imports at its top only the standard library and `common`: torch, ROS, Optuna and
the work itself (`offline`, `estimator`, `ros`) are imported inside ``run``, so
``sngnn --help`` stays fast and runs without them. A command that parses its own
arguments (``soak``) sets ``OWN_PARSER = True`` and gets everything after its name as
``args.rest``. Adding a command: a module here and its name in `sngnn_ros.cli.COMMANDS`.
"""
