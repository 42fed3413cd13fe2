"""Controllers by name, as the command line and scenarios name them, and their kinds: the one place
that knows every controller.

The defaults work on SO(3) (`dob-smc`, `i-smc`, `i-smc-encoder`, `pid`, `computed-torque-pd`);
the paper's forms on ZYX Euler angles keep their own names (`dob-smc-printed` as printed,
`dob-smc-euler`, `i-smc-euler`, `i-smc-encoder-euler`, `pid-euler`). The Euler forms cannot fly
through pitch +/-90 deg.

A controller class's kind is its index in `CLASSES`: the closed loop's compiled loop calls
`controller_step(literally(kind), ...)` (`jit.dispatch`), compiled once per kind, running that
class's step kernel (`interface.KernelController.kernels`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from smp_flightsim.control.computed_torque import ComputedTorquePD
from smp_flightsim.control.dob_smc import DobSmc, DobSmcEuler, DobSmcLevant
from smp_flightsim.control.interface import Controller, KernelController
from smp_flightsim.control.ismc import Ismc, IsmcEuler
from smp_flightsim.control.pid import CascadePid, CascadePidEuler
from smp_flightsim.jit.dispatch import by_kind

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

CLASSES: tuple[type[KernelController], ...] = (DobSmc, Ismc, CascadePid, ComputedTorquePD, DobSmcLevant, DobSmcEuler, IsmcEuler, CascadePidEuler)
controller_step = by_kind({k: cls.kernels[0] for k, cls in enumerate(CLASSES)}, "controller_step")


def make_controller(name: str) -> Controller[Any]:
    """A controller with Table III gains; ValueError naming the choices for an unknown name."""
    try:
        return FACTORIES[name]()
    except KeyError:
        raise ValueError(f"unknown controller {name!r}; choose from {', '.join(FACTORIES)}") from None


def kind(controller: Controller[Any]) -> int:
    """The kind `controller_step` flies `controller` with; TypeError for a controller without a
    compiled kernel (the closed loop flies only those)."""
    if type(controller) not in CLASSES:
        raise TypeError(f"the simulated loop flies compiled controllers (control.registry.CLASSES); {type(controller).__name__} is not one")
    return CLASSES.index(type(controller))
