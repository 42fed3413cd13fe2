"""The one catalog of JSBSim properties this project reads or writes, with units and SI conversion.

JSBSim's imperial units stop here: `read(fdm, name)` returns SI, `write(fdm, name, si_value)`
converts back. Property names were checked against JSBSim 1.3.3 (docs/jsbsim.md, Properties).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

FT = 0.3048  # m per ft
KT = 0.514444  # m/s per knot
DEG = 0.017453292519943295  # rad per deg


@dataclass(frozen=True)
class Prop:
    path: str
    unit: str  # JSBSim's unit
    to_si: float  # multiply JSBSim's value by this to get SI


CATALOG: dict[str, Prop] = {
    # state, read each step
    "time": Prop("simulation/sim-time-sec", "s", 1.0),
    "theta": Prop("attitude/theta-rad", "rad", 1.0),  # only to restart a trimmed state (the perturbation), never as attitude
    "p": Prop("velocities/p-rad_sec", "rad/s", 1.0),
    "q": Prop("velocities/q-rad_sec", "rad/s", 1.0),
    "r": Prop("velocities/r-rad_sec", "rad/s", 1.0),
    "pdot": Prop("accelerations/pdot-rad_sec2", "rad/s^2", 1.0),
    "qdot": Prop("accelerations/qdot-rad_sec2", "rad/s^2", 1.0),
    "rdot": Prop("accelerations/rdot-rad_sec2", "rad/s^2", 1.0),
    "f_pilot_x": Prop("accelerations/a-pilot-x-ft_sec2", "ft/s^2", FT),  # specific force, body axes
    "f_pilot_y": Prop("accelerations/a-pilot-y-ft_sec2", "ft/s^2", FT),
    "f_pilot_z": Prop("accelerations/a-pilot-z-ft_sec2", "ft/s^2", FT),
    "gravity": Prop("accelerations/gravity-ft_sec2", "ft/s^2", FT),
    "north": Prop("position/from-start-neu-n-ft", "ft", FT),
    "east": Prop("position/from-start-neu-e-ft", "ft", FT),
    "up": Prop("position/from-start-neu-u-ft", "ft", FT),
    "v_north": Prop("velocities/v-north-fps", "ft/s", FT),
    "v_east": Prop("velocities/v-east-fps", "ft/s", FT),
    "v_down": Prop("velocities/v-down-fps", "ft/s", FT),
    "airspeed": Prop("velocities/vt-fps", "ft/s", FT),
    "h_agl": Prop("position/h-agl-ft", "ft", FT),  # the centre of gravity above the ground
    "gear_wow": Prop("gear/wow", "-", 1.0),  # weight on any landing gear unit (JSBSim's BOGEY units)
    "alpha": Prop("aero/alpha-rad", "rad", 1.0),
    "beta": Prop("aero/beta-rad", "rad", 1.0),
    # initial conditions and set-up
    "ic_altitude": Prop("ic/h-sl-ft", "ft", FT),
    "ic_calibrated_airspeed": Prop("ic/vc-kts", "kt", KT),
    "ic_true_airspeed": Prop("ic/vt-fps", "ft/s", FT),
    "ic_heading": Prop("ic/psi-true-deg", "deg", DEG),
    "ic_latitude": Prop("ic/lat-geod-deg", "deg", DEG),
    "ic_longitude": Prop("ic/long-gc-deg", "deg", DEG),
    "ic_alpha": Prop("ic/alpha-deg", "deg", DEG),
    "ic_theta": Prop("ic/theta-deg", "deg", DEG),
    "ic_phi": Prop("ic/phi-deg", "deg", DEG),
    "engines_running": Prop("propulsion/set-running", "-", 1.0),
    "trim": Prop("simulation/do_simple_trim", "-", 1.0),
    # pilot controls (normalised, -1..1; throttle 0..1)
    "elevator": Prop("fcs/elevator-cmd-norm", "-", 1.0),
    "aileron": Prop("fcs/aileron-cmd-norm", "-", 1.0),
    "rudder": Prop("fcs/rudder-cmd-norm", "-", 1.0),
    "throttle": Prop("fcs/throttle-cmd-norm", "-", 1.0),
}
CONTROLS = ("elevator", "aileron", "rudder", "throttle")


def read(fdm: Any, name: str) -> float:
    """The SI value of catalog entry `name`."""
    p = CATALOG[name]
    return float(fdm[p.path]) * p.to_si


def write(fdm: Any, name: str, si_value: float) -> None:
    """Set catalog entry `name` from an SI value."""
    p = CATALOG[name]
    fdm[p.path] = si_value / p.to_si


def node(fdm: Any, name: str) -> Any:
    """JSBSim's property node of catalog entry `name`, for reading and writing it every step
    without a path lookup (`get_double_value()`, `set_double_value(v)`, in JSBSim's unit);
    KeyError naming the path when the aircraft lacks it."""
    path = CATALOG[name].path
    found = fdm.get_property_manager().get_node(path)
    if found is None:
        raise KeyError(path)
    return found
