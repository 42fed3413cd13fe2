"""Identifying a rig from its run logs (`launch.py identify`): the signals a log gives (`signals`),
the estimators (`estimate`), the rig description and report they make (`result`)."""
