"""JSBSim as the trajectory source: fly a `Maneuver` and return a `FlightTrajectory` in SI.

JSBSim's data (aircraft, engines, systems) come from the pip wheel (`jsbsim.get_default_root_dir()`).
Runs are deterministic. Every JSBSim instance of the product is made by `load_aircraft`, which
points the aircraft's own <output> directives into a folder of the caller's before the model is
loaded (an aircraft such as the c172x would otherwise write JSBout172B.csv into the working
directory; a folder where it cannot be written makes JSBSim print an error) and disables them. JSBSim's start-up banner and its messages go to the process's stdout from C++; they are
silenced (`quiet_stdout`) so that a command's output stays clean.

The attitude is JSBSim's own direction-cosine matrix (`get_propagate().get_Tl2b()`, NED -> body,
the matrix of its attitude quaternion), turned into a quaternion; the body rates p, q, r and their
derivatives are JSBSim's properties. Its Euler angles are never used: at +/-90 deg pitch JSBSim
forces yaw to 0 and its theta, an arcsine, is ill-conditioned there. `get_Tl2b` returns a new
`numpy.matrix` every step, about 4.5 us (measured here: a 60 s flight at 120 Hz spends about 35 ms
in it), the price of a singularity-free attitude. No property carries the quaternion.
"""

from __future__ import annotations

import array
import contextlib
import math
import os
import sys
import tempfile
import warnings
from bisect import bisect_left
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from aircraft.ground import find_impact
from aircraft.maneuver import TRIM_MODES, ControlInput, Maneuver, ManeuverError
from aircraft.properties import CATALOG, node, read, write
from aircraft.trajectory import FlightTrajectory, quaternions_from_matrices


class FlightError(ManeuverError):
    """JSBSim could not fly the maneuver (unknown aircraft, failed trim, divergence)."""


def known_aircraft() -> list[str]:
    """Aircraft shipped with the jsbsim wheel."""
    import jsbsim

    root = Path(jsbsim.get_default_root_dir()) / "aircraft"
    return sorted(p.name for p in root.iterdir() if (p / f"{p.name}.xml").is_file())


def check_aircraft(aircraft: str) -> None:
    """FlightError unless JSBSim ships `aircraft`."""
    if aircraft not in known_aircraft():
        raise FlightError(f"unknown aircraft {aircraft!r}; JSBSim ships {', '.join(known_aircraft())}")


@contextlib.contextmanager
def quiet_stdout() -> Iterator[None]:
    """Send file descriptor 1 (C++ std::cout: JSBSim's banner and messages) to the null device meanwhile."""
    sys.stdout.flush()
    saved = os.dup(1)
    with open(os.devnull, "wb") as null:
        os.dup2(null.fileno(), 1)
        try:
            yield
        finally:
            sys.stdout.flush()
            os.dup2(saved, 1)
            os.close(saved)


_STATE = ("time", "p", "q", "r", "pdot", "qdot", "rdot", "f_pilot_x", "f_pilot_y", "f_pilot_z", "gravity", "north", "east", "up",
          "v_north", "v_east", "v_down", "airspeed", "alpha", "beta", "h_agl", "gear_wow")  # fmt: skip


def load_aircraft(aircraft: str, output_dir: str) -> Any:
    """A JSBSim FGFDMExec with `aircraft` loaded from the wheel's data, quiet: debug output off, the
    aircraft's own outputs pointed into output_dir (a temporary folder of the caller's, kept while
    the instance lives) before the model is loaded, then disabled (module docstring). Call it
    inside `quiet_stdout`. FlightError for an aircraft JSBSim does not ship or cannot load."""
    import jsbsim

    check_aircraft(aircraft)
    jsbsim.FGJSBBase().debug_lvl = 0
    fdm = jsbsim.FGFDMExec(None)
    fdm.set_output_path(output_dir)
    if not fdm.load_model(aircraft):
        raise FlightError(f"JSBSim could not load aircraft {aircraft!r}")
    fdm.disable_output()
    return fdm


def check_finite(rec: np.ndarray, attitude: np.ndarray, rate_hz: float) -> None:
    """FlightError at the first sample where JSBSim's state is NaN or infinite (a diverged flight)."""
    ok = np.all(np.isfinite(rec), axis=1) & np.all(np.isfinite(attitude), axis=1)
    if not np.all(ok):
        bad = int(np.argmin(ok))
        raise FlightError(f"the flight diverged (NaN or infinity) at t = {(bad + 1) / rate_hz:.2f} s")


def _commands(base: float, inputs: Sequence[ControlInput], to_si: float, n: int, rate_hz: float) -> list[float]:
    """A control's JSBSim command at each step k (t = k / rate_hz): (base + the values of the inputs
    held at t) / to_si. The inputs held only change where t crosses a start or stop, so the command
    is evaluated once per stretch between crossings."""
    times = [k / rate_hz for k in range(n)]
    edges = sorted({0, n, *(bisect_left(times, s) for i in inputs for s in (i.start_s, i.stop_s))})
    out: list[float] = []
    for a, b in zip(edges, edges[1:]):
        t = times[a]
        out += [(base + sum(i.value for i in inputs if i.start_s <= t < i.stop_s)) / to_si] * (b - a)
    return out


def jsbsim_trajectory(m: Maneuver) -> FlightTrajectory:
    """The trajectory JSBSim flies for `m` (trimmed, excited by its inputs), up to an impact with the
    ground where it has one (`aircraft.ground`; meta["impact"]); `FlightError` with a one-line
    reason on failure."""
    import jsbsim

    n = int(round(m.duration_s * m.rate_hz))
    with tempfile.TemporaryDirectory(prefix="smp-jsbsim-") as outputs, quiet_stdout(), warnings.catch_warnings():
        fdm = load_aircraft(m.aircraft, outputs)
        fdm.set_dt(1.0 / m.rate_hz)
        # position before airspeed (docs/jsbsim.md, Initial conditions and trim: the other order changes vc)
        write(fdm, "ic_latitude", m.latitude_rad)
        write(fdm, "ic_longitude", m.longitude_rad)
        write(fdm, "ic_altitude", m.altitude_m)
        write(fdm, "ic_heading", m.heading_rad)
        write(fdm, "ic_calibrated_airspeed", m.airspeed_cas_m_s)
        write(fdm, "engines_running", -1)
        fdm.run_ic()
        mode = TRIM_MODES[m.trim]
        if mode is not None:
            try:
                write(fdm, "trim", mode)
            except jsbsim.TrimFailureError:
                raise FlightError(
                    f"{m.aircraft} does not trim at {m.altitude_m / 0.3048:.0f} ft and {m.airspeed_cas_m_s / 0.514444:.0f} KCAS ({m.trim} trim)"
                ) from None
        if m.airspeed_delta_m_s:
            vt, alpha, theta = read(fdm, "airspeed"), read(fdm, "alpha"), read(fdm, "theta")
            write(fdm, "ic_true_airspeed", vt + m.airspeed_delta_m_s)
            write(fdm, "ic_alpha", alpha)
            write(fdm, "ic_theta", theta)
            fdm.run_ic()
        used = sorted({i.control for i in m.inputs})
        try:
            base = {c: read(fdm, c) for c in used}
            inputs = {c: [i for i in m.inputs if i.control == c] for c in used}
            controls = [
                (node(fdm, c).set_double_value, _commands(base[c], inputs[c], CATALOG[c].to_si, n, m.rate_hz)) for c in used
            ]
        except KeyError as exc:
            raise FlightError(f"aircraft {m.aircraft} has no control property {exc.args[0]}") from None
        t0 = read(fdm, "time")
        try:
            getters = [node(fdm, k).get_double_value for k in _STATE]
        except KeyError as exc:
            raise FlightError(f"aircraft {m.aircraft} lacks property {exc.args[0]}") from None
        structure = structure_contacts(fdm)
        getters += [fdm.get_property_manager().get_node(p).get_double_value for p in structure]
        scale = np.array([CATALOG[k].to_si for k in _STATE])
        values = array.array("d")  # the state, row after row
        tl2b: list[Any] = []  # JSBSim's NED -> body matrices
        add_row, add_tl2b, get_tl2b, run = values.fromlist, tl2b.append, fdm.get_propagate().get_Tl2b, fdm.run
        warnings.simplefilter("ignore", PendingDeprecationWarning)  # get_Tl2b returns numpy.matrix, which numpy deprecates
        for k in range(n):
            for set_value, command in controls:
                set_value(command[k])
            if not run():
                raise FlightError(f"JSBSim stopped at t = {k / m.rate_hz:.2f} s")
            add_row([get() for get in getters])
            add_tl2b(get_tl2b())
    raw = np.frombuffer(values).reshape(n, len(_STATE) + len(structure))
    ground = {k: raw[:, _STATE.index(k)] * CATALOG[k].to_si for k in ("time", "v_down", "gear_wow", "h_agl")}
    impact = find_impact(ground["time"] - t0, ground["v_down"], ground["gear_wow"] > 0.5, raw[:, len(_STATE) :] > 0.5, ground["h_agl"],
                         tuple(f"contact {p.split('/')[1]}" for p in structure))  # fmt: skip
    if impact is not None:  # the flight ends there; what JSBSim did after it is not used (nor checked)
        n = int(np.searchsorted(ground["time"] - t0, impact.at_s, side="right"))
    rec = raw[:n, : len(_STATE)] * scale
    col = {k: rec[:, i] for i, k in enumerate(_STATE)}
    stack = lambda *ks: np.column_stack([col[k] for k in ks])  # noqa: E731
    body_to_ned = np.transpose(np.asarray(tl2b[:n], dtype=np.float64).reshape(n, 3, 3), (0, 2, 1))
    check_finite(rec, body_to_ned.reshape(n, 9), m.rate_hz)
    quat = quaternions_from_matrices(body_to_ned)
    return FlightTrajectory(
        time_s=col["time"] - t0,  # the first sample is one step after the start
        position_ned_m=np.column_stack([col["north"], col["east"], -col["up"]]),
        velocity_ned_m_s=stack("v_north", "v_east", "v_down"),
        quaternion_wxyz=quat,
        body_rates_rad_s=stack("p", "q", "r"),
        body_accel_rad_s2=stack("pdot", "qdot", "rdot"),
        specific_force_body_m_s2=stack("f_pilot_x", "f_pilot_y", "f_pilot_z"),
        gravity_m_s2=col["gravity"],
        airspeed_m_s=col["airspeed"],
        alpha_rad=col["alpha"],
        beta_rad=col["beta"],
        meta={
            "maneuver": m.name,
            "aircraft": m.aircraft,
            "altitude_ft": m.altitude_m / 0.3048,
            "airspeed_kcas": m.airspeed_cas_m_s / 0.514444,
            "rate_hz": m.rate_hz,
            "trim": m.trim,
            "trim_controls": base,
            "heading_deg": math.degrees(m.heading_rad),
            "impact": None if impact is None else impact.as_dict(),
        },
    )


def structure_contacts(fdm: Any) -> list[str]:
    """The WOW properties of the aircraft's structural contact points (`contact/unit[i]/WOW`: a wing
    tip, the tail; JSBSim names its landing gear `gear/unit[i]`)."""
    return [line.split(" ")[0] for line in fdm.query_property_catalog("contact/unit").splitlines() if line.split(" ")[0].endswith("/WOW")]
