"""The commands behind `launch.py`, one module each: its `HELP` (and `DESCRIPTION`), its
`add_arguments(parser)` and its `run(args) -> exit status`; `NAME` where the command's name is not
the module's. `COMMANDS` lists them in the order `launch.py --help` shows."""

COMMANDS = ("simulate", "workspace", "maneuvers", "fly", "live", "emulate", "keyfile", "view", "replay", "runs", "paper", "tune", "campaign",
            "report", "omct", "regress")  # fmt: skip
