"""`launch.py maneuvers`: the built-in maneuvers, one line each, then what each flies."""

from __future__ import annotations

import argparse

from aircraft.maneuver import builtin_maneuvers, resolve

HELP = "list the built-in maneuvers: name, aircraft, start, duration, what it flies"


def add_arguments(p: argparse.ArgumentParser) -> None:
    """No options."""


def run(args: argparse.Namespace) -> int:
    for name in builtin_maneuvers():
        m = resolve(name)
        print(f"{name:<12} {m.aircraft:<10} {m.altitude_m / 0.3048:6.0f} ft {m.airspeed_cas_m_s / 0.514444:4.0f} KCAS {m.duration_s:5.0f} s  {m.description}")
    return 0
