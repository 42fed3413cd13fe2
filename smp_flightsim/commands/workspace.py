"""`launch.py workspace`: the reachable workspace computed from the kinematics, beside Table II."""

from __future__ import annotations

import argparse

from smp_flightsim.model.workspace import comparison_table, compute_workspace

HELP = "print the reachable workspace computed from the kinematics beside Table II"


def add_arguments(p: argparse.ArgumentParser) -> None:
    """No options."""


def run(args: argparse.Namespace) -> int:
    rows = [("quantity", "computed from Eq. (1) and Table I", "Table II")] + comparison_table(compute_workspace())
    widths = [max(len(r[i]) for r in rows) for i in range(3)]
    for k, r in enumerate(rows):
        print("  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip())
        if k == 0:
            print("  ".join("-" * w for w in widths))
    print("Z is the height of the cockpit centre above the base. Table II's Y range is not reachable;")
    print("its Z acceleration (2.5) is not reproduced. Stage acceleration 4.9 m/s^2 is assumed (not in Table I).")
    return 0
