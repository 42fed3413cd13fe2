"""Controllers by name, as the command line and scenarios name them.

The defaults work on SO(3) (`dob-smc`, `i-smc`, `i-smc-encoder`, `pid`, `computed-torque-pd`);
the paper's forms on ZYX Euler angles keep their own names (`dob-smc-printed` as printed,
`dob-smc-euler`, `i-smc-euler`, `i-smc-encoder-euler`, `pid-euler`). The Euler forms cannot fly
through pitch +/-90 deg.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from smp_flightsim.control.computed_torque import ComputedTorquePD
from smp_flightsim.control.dob_smc import DobSmc, DobSmcEuler, DobSmcLevant
from smp_flightsim.control.interface import Controller
from smp_flightsim.control.ismc import Ismc, IsmcEuler
from smp_flightsim.control.pid import CascadePid, CascadePidEuler

FACTORIES: dict[str, Callable[[], Controller[Any]]] = {
    "dob-smc": DobSmc,
    "dob-smc-levant": DobSmcLevant,
    "i-smc": Ismc,
    "i-smc-encoder": lambda: Ismc(rate_source="encoder", name="i-smc-encoder"),
    "pid": CascadePid,
    "computed-torque-pd": ComputedTorquePD,
    "dob-smc-euler": DobSmcEuler,
    "dob-smc-printed": DobSmcEuler.printed,
    "i-smc-euler": IsmcEuler,
    "i-smc-encoder-euler": lambda: IsmcEuler(rate_source="encoder", name="i-smc-encoder-euler"),
    "pid-euler": CascadePidEuler,
}
SO3_PAPER_CONTROLLERS = ("pid", "i-smc", "i-smc-encoder", "dob-smc-levant", "dob-smc")
EULER_PAPER_CONTROLLERS = ("pid-euler", "i-smc-euler", "i-smc-encoder-euler", "dob-smc-euler", "dob-smc-printed")
PAPER_CONTROLLERS = SO3_PAPER_CONTROLLERS + EULER_PAPER_CONTROLLERS


def make_controller(name: str) -> Controller[Any]:
    """A controller with Table III gains; ValueError naming the choices for an unknown name."""
    try:
        return FACTORIES[name]()
    except KeyError:
        raise ValueError(f"unknown controller {name!r}; choose from {', '.join(FACTORIES)}") from None
