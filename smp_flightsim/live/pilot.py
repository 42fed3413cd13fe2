"""A pilot in the loop: JSBSim in this process, flown from stick, rudder and throttle, giving the
net-FDM samples a FlightGear packet would carry (`launch.py live --pilot`).

Controls are normalised and pilot-sided: `aileron` > 0 is stick right (roll right), `elevator` > 0
stick back (nose up), `rudder` > 0 right pedal (nose right), `throttle` 0 idle .. 1 full, all
engines. JSBSim's own commands have elevator > 0 nose down and rudder > 0 nose left (checked on the
c172x and f16 in tests/test_pilot.py; FlightGear negates its rudder the same way), so
`fcs/elevator-cmd-norm` = trim - elevator, `fcs/aileron-cmd-norm` = trim + aileron,
`fcs/rudder-cmd-norm` = trim - rudder, each clipped to [-1, 1]; the trim terms are what JSBSim's
full trim left in those commands (its pitch trim goes to `fcs/pitch-trim-cmd-norm`, which stays).

Time is an argument: `advance(dt_s)` steps JSBSim by whole steps of its own dt and never reads a
clock; the caller paces it. `sim_time_s` counts those steps from the start, through trims and
resets, so it never goes back.
"""

from __future__ import annotations

import math
import tempfile
import threading
from dataclasses import dataclass

from aircraft.jsbsim_source import FlightError, check_aircraft, load_aircraft, quiet_stdout
from aircraft.properties import FT, KT, read, write
from smp_flightsim.live import netfdm

# JSBSim's state as FlightGear's net-FDM packet carries it (JSBSim's FGOutputFG), in NetFdmSample order, with the factor to SI
_SAMPLE = (("position/long-gc-rad", 1.0), ("position/lat-geod-rad", 1.0), ("position/h-sl-ft", netfdm.FT),
           ("attitude/phi-rad", 1.0), ("attitude/theta-rad", 1.0), ("attitude/psi-rad", 1.0),
           ("velocities/phidot-rad_sec", 1.0), ("velocities/thetadot-rad_sec", 1.0), ("velocities/psidot-rad_sec", 1.0),
           ("aero/alpha-rad", 1.0), ("aero/beta-rad", 1.0), ("velocities/vc-kts", netfdm.KT),
           ("velocities/u-fps", netfdm.FT), ("velocities/v-fps", netfdm.FT), ("velocities/w-fps", netfdm.FT),
           ("accelerations/a-pilot-x-ft_sec2", netfdm.FT), ("accelerations/a-pilot-y-ft_sec2", netfdm.FT),
           ("accelerations/a-pilot-z-ft_sec2", netfdm.FT))  # fmt: skip
_STICK = ("aileron", "elevator", "rudder")
_SIGN = {"aileron": 1.0, "elevator": -1.0, "rudder": -1.0}  # JSBSim's command per unit of the pilot's


@dataclass(frozen=True)
class PilotControls:
    """Stick and pedals in [-1, 1] (aileron > 0 roll right, elevator > 0 nose up, rudder > 0 nose
    right; 0 is the trimmed position), throttle in [0, 1]; ValueError for anything else."""

    aileron: float = 0.0
    elevator: float = 0.0
    rudder: float = 0.0
    throttle: float = 0.0

    def __post_init__(self) -> None:
        for name in (*_STICK, "throttle"):
            value, lo = getattr(self, name), 0.0 if name == "throttle" else -1.0
            if not lo <= value <= 1.0:  # also NaN
                raise ValueError(f"{name} = {value!r} is outside [{lo:g}, 1]")


class Pilot:
    """One JSBSim aircraft flown from `PilotControls`, trimmed in level flight at the start.

    Thread-safe: the controls, trim and reset may come from a GUI thread while another thread
    calls `advance`. FlightError (a ValueError) with one line for an unknown aircraft, a failed
    trim or a diverged flight."""

    def __init__(self, aircraft: str = "c172x", altitude_ft: float = 4000.0, airspeed_kcas: float = 100.0,
                 output_rate_hz: float = 60.0) -> None:  # fmt: skip
        check_aircraft(aircraft)  # before the folder below is made
        if not (math.isfinite(altitude_ft) and math.isfinite(airspeed_kcas) and airspeed_kcas > 0 and output_rate_hz > 0):
            raise ValueError(f"altitude {altitude_ft} ft, airspeed {airspeed_kcas} kt, output rate {output_rate_hz} Hz: finite, the last two > 0")
        self._aircraft = aircraft
        self._initial = (0.0, 0.0, altitude_ft * FT, 0.0, airspeed_kcas * KT)  # latitude, longitude, altitude, heading, CAS (SI)
        self._rate_hz = output_rate_hz
        self._lock = threading.Lock()
        self._outputs = tempfile.TemporaryDirectory(prefix="smp-jsbsim-")  # where JSBSim's own outputs point (`load_aircraft`), removed with the pilot
        self._steps = 0  # JSBSim steps since the start
        self._last_output = 0  # index of the last output boundary passed (k / output_rate_hz)
        self.reset()
        if output_rate_hz > 1.0 / self._dt:
            raise ValueError(f"output rate {output_rate_hz} Hz is above JSBSim's step rate {1.0 / self._dt:g} Hz")

    @property
    def aircraft(self) -> str:
        return self._aircraft

    @property
    def sim_time_s(self) -> float:
        """Simulated time flown (s): whole JSBSim steps since the start, through trims and resets."""
        return self._steps * self._dt

    @property
    def controls(self) -> PilotControls:
        """The controls held now (after a trim or reset: stick centred, the trimmed throttle)."""
        return self._controls

    def set_controls(self, controls: PilotControls) -> None:
        """Hold `controls` from the next `advance` on."""
        with self._lock:
            self._controls = controls

    def trim(self) -> PilotControls:
        """Level, wings-level flight at the current position, altitude, heading and calibrated
        airspeed: JSBSim restarts there (the attitude and rates jump to the trimmed ones) and runs
        its full trim; the trimmed surfaces become the stick's neutral and the controls become
        stick centred at the trimmed throttle (returned). FlightError if it does not trim (the
        aircraft is then level there with the previous neutral and controls)."""
        with self._lock:
            s = self._sample()
            return self._trim_at(s.latitude_rad, s.longitude_rad, s.altitude_m, s.euler_rad[2], s.airspeed_cas_m_s)

    def reset(self) -> PilotControls:
        """A fresh JSBSim at the initial conditions, trimmed (a diverged flight recovers only this
        way; time requested and not flown is dropped); returns the controls, as `trim`."""
        with self._lock:
            with quiet_stdout():  # JSBSim's banner
                fdm = load_aircraft(self._aircraft, self._outputs.name)
            self._fdm, self._dt = fdm, fdm.get_delta_t()
            self._requested_s = self._steps * self._dt  # the time asked for by advance, summed (less any not flown before a reset)
            self._engines = fdm.get_propulsion().get_num_engines()
            return self._trim_at(*self._initial)

    def _trim_at(self, latitude_rad: float, longitude_rad: float, altitude_m: float, heading_rad: float, cas_m_s: float) -> PilotControls:
        """Restart JSBSim there in level flight and trim it (the lock held)."""
        import jsbsim

        fdm = self._fdm
        # position before airspeed (docs/jsbsim.md, Initial conditions and trim)
        ic = (("ic_latitude", latitude_rad), ("ic_longitude", longitude_rad), ("ic_altitude", altitude_m), ("ic_heading", heading_rad),
              ("ic_calibrated_airspeed", cas_m_s), ("engines_running", -1))  # fmt: skip
        for name, value in ic:
            write(fdm, name, value)
        with quiet_stdout():
            fdm.run_ic()  # it reopens the aircraft's own output, and says so on stdout
            try:
                write(fdm, "trim", 1)
            except jsbsim.TrimFailureError:
                raise FlightError(f"{self._aircraft} does not trim at {altitude_m / FT:.0f} ft and {cas_m_s / KT:.0f} KCAS") from None
        self._neutral = {c: read(fdm, c) for c in _STICK}
        self._controls = PilotControls(throttle=read(fdm, "throttle"))
        return self._controls

    def advance(self, dt_s: float) -> list[netfdm.NetFdmSample]:
        """Fly `dt_s` more seconds: whole JSBSim steps until its time catches up with all the time
        requested so far, under the controls held; one sample per 1 / output_rate_hz boundary
        passed (the state at the first step on or after it). FlightError if JSBSim stops or its
        state is NaN or infinite (no sample is made from it)."""
        if not (math.isfinite(dt_s) and dt_s >= 0):
            raise ValueError(f"dt_s = {dt_s} must be finite and >= 0")
        with self._lock:
            fdm, c = self._fdm, self._controls
            for name in _STICK:
                write(fdm, name, min(1.0, max(-1.0, self._neutral[name] + _SIGN[name] * getattr(c, name))))
            for i in range(self._engines):
                fdm[f"fcs/throttle-cmd-norm[{i}]"] = c.throttle
            self._requested_s += dt_s
            out = []
            while (self._steps + 1) * self._dt <= self._requested_s + 1e-9:
                if not fdm.run():
                    raise FlightError(f"JSBSim stopped at t = {self.sim_time_s:.2f} s")
                self._steps += 1
                k = math.floor(self._steps * self._dt * self._rate_hz + 1e-9)
                if k > self._last_output:
                    self._last_output = k
                    out.append(self._sample())
            return out

    def _sample(self) -> netfdm.NetFdmSample:
        v = [self._fdm[path] * to_si for path, to_si in _SAMPLE]
        if not all(math.isfinite(x) for x in v):
            raise FlightError(f"the flight diverged (NaN or infinity) at t = {self.sim_time_s:.2f} s; reset to fly again")
        return netfdm.NetFdmSample(v[0], v[1], v[2], (v[3], v[4], v[5]), (v[6], v[7], v[8]), v[9], v[10], v[11], (v[12], v[13], v[14]),
                                   (v[15], v[16], v[17]))  # fmt: skip
