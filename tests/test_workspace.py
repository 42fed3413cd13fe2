"""The workspace computed from the stage limits, against docs/paper-notes.md (The workspace and Table II) and Table II."""

import math

import numpy as np
import pytest

from smp_flightsim.model.workspace import comparison_table, compute_workspace

WS = compute_workspace()


def test_position_ranges_match_notes():
    assert WS.x_range_m == pytest.approx((-0.360, 0.267), abs=1e-3)
    assert WS.y_range_m == pytest.approx((-0.312, 0.312), abs=1e-3)
    assert WS.z_range_m[1] - WS.z_range_m[0] == pytest.approx(0.296, abs=1e-3)


def test_table_ii_y_range_is_unreachable():
    assert WS.y_range_m[1] < 0.43
    z = WS.neutral_m[2]
    assert not WS.contains(np.array([0.0, 0.43, z]))
    assert WS.contains(np.array(WS.neutral_m))


def test_rates_reproduce_table_ii():
    assert WS.velocity_m_s == pytest.approx((0.500, 0.577, 0.571), abs=1e-3)
    assert WS.acceleration_m_s2[:2] == pytest.approx((4.9, 5.66), abs=0.01)
    deg = [math.degrees(r) for r in WS.angular_rate_rad_s]
    assert deg == pytest.approx([32.3, 37.4, 57.6], abs=0.06)


def test_comparison_table_has_every_row():
    names = [r[0] for r in comparison_table(WS)]
    assert len(names) == 13 and names[0].startswith("X position")
