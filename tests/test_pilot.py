"""The pilot in the loop (smp_flightsim.live.pilot): trimmed start, the controls' signs on two
aircraft, trim, reset, the output rate on simulated time, the samples against JSBSim's own
FlightGear packet, bad input and a diverged flight."""

from __future__ import annotations

import math
import socket

import numpy as np
import pytest

from aircraft.jsbsim_source import FlightError
from smp_flightsim.live.netfdm import FT, KT, decode, encode
from smp_flightsim.live.pilot import Pilot, PilotControls


def _deg(samples, field, i):
    return np.degrees([getattr(s, field)[i] for s in samples])


def test_it_starts_level_and_trimmed():
    pilot = Pilot()
    assert pilot.aircraft == "c172x" and pilot.sim_time_s == 0.0
    assert pilot.controls.aileron == pilot.controls.elevator == pilot.controls.rudder == 0.0 and 0.3 < pilot.controls.throttle < 1.0
    samples = pilot.advance(5.0)
    assert np.abs(_deg(samples, "euler_rad", 0)).max() < 1.0
    assert np.abs(_deg(samples, "euler_rates_rad_s", 1)).max() < 0.1
    assert all(abs(s.altitude_m / FT - 4000.0) < 20.0 and abs(s.airspeed_cas_m_s / KT - 100.0) < 1.0 for s in samples)
    assert all(abs(np.linalg.norm(s.specific_force_body_m_s2) - 9.8) < 0.1 for s in samples)  # 1 g, up


@pytest.mark.parametrize(("aircraft", "kcas"), [("c172x", 100.0), ("f16", 300.0)])
def test_the_controls_move_the_aircraft_the_pilots_way(aircraft, kcas):
    """Stick right banks right, stick back pitches up, right pedal yaws right (sideslip to the left)."""
    for name in ("aileron", "elevator", "rudder"):
        pilot = Pilot(aircraft, airspeed_kcas=kcas)
        start = pilot.advance(0.1)[-1]
        pilot.set_controls(PilotControls(**{name: 0.5}, throttle=pilot.controls.throttle))
        s = pilot.advance(2.0 if name == "aileron" else 1.0)[-1]
        if name == "aileron":
            assert math.degrees(s.euler_rad[0]) > 10.0
        elif name == "elevator":
            assert math.degrees(s.euler_rad[1] - start.euler_rad[1]) > 3.0 and s.euler_rates_rad_s[1] > 0.0
        else:
            assert math.remainder(s.euler_rad[2] - start.euler_rad[2], math.tau) > 0.0 and s.beta_rad < -math.radians(0.2)


def test_trim_levels_the_wings_where_it_is_and_centres_the_stick():
    pilot = Pilot()
    pilot.set_controls(PilotControls(aileron=0.3, elevator=0.1, throttle=1.0))
    before = pilot.advance(3.0)[-1]
    assert math.degrees(before.euler_rad[0]) > 20.0
    controls = pilot.trim()
    assert controls == pilot.controls and controls.aileron == controls.elevator == controls.rudder == 0.0
    after = pilot.advance(2.0)
    assert np.abs(_deg(after, "euler_rad", 0)).max() < 1.0 and np.abs(_deg(after, "euler_rates_rad_s", 1)).max() < 0.2
    assert abs(after[-1].altitude_m - before.altitude_m) < 5.0 and abs(after[-1].airspeed_cas_m_s - before.airspeed_cas_m_s) < 0.5


def test_reset_flies_the_start_again_and_the_clock_goes_on():
    fresh = Pilot().advance(1.0)
    pilot = Pilot()
    pilot.set_controls(PilotControls(aileron=0.4, rudder=-0.2, throttle=0.3))
    pilot.advance(2.0)
    assert pilot.reset() == Pilot().controls
    assert pilot.advance(1.0) == fresh  # a fresh JSBSim at the initial conditions: the same flight, bit for bit
    assert pilot.sim_time_s == pytest.approx(3.0)


def test_samples_come_at_the_output_rate_of_simulated_time():
    pilot = Pilot()
    assert len(pilot.advance(1.0)) == 60 and pilot.sim_time_s == pytest.approx(1.0)
    assert sum(len(pilot.advance(0.02)) for _ in range(50)) == 60  # whatever the caller's steps
    assert pilot.advance(0.004) == [] and pilot.sim_time_s == pytest.approx(2.0)  # less than one JSBSim step: nothing yet
    assert sum(len(pilot.advance(0.004)) for _ in range(5)) == 1  # 0.024 s: two steps more, one boundary
    slow = Pilot(output_rate_hz=50.0)
    assert len(slow.advance(1.0)) == 50 and len(slow.advance(0.5)) == 25
    with pytest.raises(ValueError, match="above JSBSim's step rate"):
        Pilot(output_rate_hz=500.0)


def test_a_sample_round_trips_through_the_packet():
    pilot = Pilot()
    pilot.set_controls(PilotControls(aileron=0.3, elevator=0.2, throttle=0.9))
    s = pilot.advance(1.5)[-1]
    back = decode(encode(s))
    assert back.altitude_m == s.altitude_m and back.latitude_rad == s.latitude_rad and back.longitude_rad == s.longitude_rad  # doubles
    for field in ("euler_rad", "euler_rates_rad_s", "velocity_body_m_s", "specific_force_body_m_s2"):
        np.testing.assert_allclose(getattr(back, field), getattr(s, field), rtol=1e-6, atol=1e-6)  # floats
    assert back.airspeed_cas_m_s == pytest.approx(s.airspeed_cas_m_s, rel=1e-6)
    assert back.alpha_rad == pytest.approx(s.alpha_rad, rel=1e-6) and back.beta_rad == pytest.approx(s.beta_rad, rel=1e-6)


def test_a_sample_is_what_jsbsims_own_flightgear_output_sends(tmp_path):
    """The same JSBSim, given a FLIGHTGEAR output directive (white box: the Pilot's FGFDMExec),
    sends a packet every step; the last one decodes to the Pilot's last sample, to float32."""
    pilot = Pilot(output_rate_hz=120.0)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        directive = tmp_path / "out.xml"
        directive.write_text(f'<output name="127.0.0.1" type="FLIGHTGEAR" protocol="UDP" port="{sock.getsockname()[1]}" rate="120"/>\n')
        assert pilot._fdm.set_output_directive(str(directive))
        pilot._fdm.enable_output()
        pilot.trim()  # JSBSim opens the new output on its next initialisation
        pilot.set_controls(PilotControls(aileron=0.3, elevator=0.2, rudder=0.1, throttle=0.9))
        mine = pilot.advance(1.0)
        sock.settimeout(2.0)
        packets = []
        while len(packets) < 121:  # one from the trim's restart, then one per step
            packets.append(decode(sock.recvfrom(2048)[0]))
    s, p = mine[-1], packets[-1]
    assert (p.longitude_rad, p.latitude_rad, p.altitude_m) == pytest.approx((s.longitude_rad, s.latitude_rad, s.altitude_m), rel=1e-12)
    for field in ("euler_rad", "euler_rates_rad_s", "velocity_body_m_s", "specific_force_body_m_s2"):
        np.testing.assert_allclose(getattr(p, field), getattr(s, field), rtol=1e-6, atol=1e-6, err_msg=field)
    assert (p.alpha_rad, p.beta_rad, p.airspeed_cas_m_s) == pytest.approx((s.alpha_rad, s.beta_rad, s.airspeed_cas_m_s), rel=1e-6)


@pytest.mark.parametrize(
    "kwargs",
    [{"aileron": 1.5}, {"elevator": -1.01}, {"rudder": math.nan}, {"aileron": math.inf}, {"throttle": -0.1}, {"throttle": 1.2}],
)
def test_bad_control_values_are_refused(kwargs):
    name = next(iter(kwargs))
    with pytest.raises(ValueError, match=f"^{name} = .* is outside"):
        PilotControls(**kwargs)


def test_bad_arguments_and_an_unknown_aircraft_are_refused():
    with pytest.raises(FlightError, match="unknown aircraft 'nope'; JSBSim ships .*c172x"):
        Pilot("nope")
    pilot = Pilot()
    for dt in (-0.01, math.nan, math.inf):
        with pytest.raises(ValueError, match="dt_s"):
            pilot.advance(dt)


def test_a_diverged_flight_gives_an_error_not_samples_and_reset_recovers():
    pilot = Pilot()
    pilot.advance(0.5)
    pilot._fdm["fcs/pitch-trim-cmd-norm"] = math.nan  # white box: a NaN into JSBSim's flight controls
    with pytest.raises(FlightError, match="diverged"):
        pilot.advance(0.5)
    with pytest.raises(FlightError, match="diverged"):
        pilot.trim()
    pilot.reset()
    samples = pilot.advance(1.0)
    assert len(samples) == 60 and abs(samples[-1].euler_rad[0]) < math.radians(1.0)
