"""The commands behind `launch.py`, one module each: its `HELP` (and `DESCRIPTION`), its
`add_arguments(parser)` and its `run(args) -> exit status`. `COMMANDS` maps each command's name to
its module, in the order `launch.py --help` shows them."""

COMMANDS = {"simulate": "simulate", "workspace": "workspace", "maneuvers": "maneuvers", "fly": "fly", "live": "live", "emulate-hardware": "emulate",
            "key-file": "keyfile", "view": "view", "replay": "replay", "runs": "runs", "paper": "paper", "tune": "tune", "rig": "rig", "identify": "identify", "campaign": "campaign",
            "report": "report", "omct": "omct", "regress": "regress"}  # fmt: skip
