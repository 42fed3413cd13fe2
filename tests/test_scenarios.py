"""Scenarios as data: the built-ins load; bad files give one clear error naming file and line."""

import math

import pytest

from smp_flightsim.model.uncertainty import CoulombFriction, InertiaMismatch, KinematicStep
from smp_flightsim.paper.scenario import ScenarioError, builtin_scenarios, load_scenario

EXPECTED = ["step-roll", "sine-roll", "circle", "robust-kinematic", "robust-dynamic", "friction", "inertia", "inertia-minus"]


def test_builtins_are_the_papers_experiments():
    s = builtin_scenarios()
    assert list(s) == EXPECTED
    assert s["robust-kinematic"].uncertainty.get(KinematicStep).start_s == 10.0
    assert s["friction"].uncertainty.get(CoulombFriction).torque[3] == 3.0
    assert s["inertia-minus"].uncertainty.get(InertiaMismatch).axial_kg_m2 == -10.0
    assert s["robust-dynamic"].initial.rate[3] == pytest.approx(math.radians(10))
    assert s["circle"].initial.pose[1] == pytest.approx(0.15)


GOOD = """
name = "mine"
duration_s = 5.0
commanded_axes = ["roll"]
[reference]
kind = "hold"
pose_m_deg = [0, 0, 0, 10, 0, 0]
"""


def test_a_user_file_loads(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text(GOOD)
    s = load_scenario(p)
    assert s.name == "mine" and s.reference.pose[3] == pytest.approx(math.radians(10))


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (GOOD.replace('kind = "hold"', 'kind = "hold'), "line 6"),
        (GOOD + "\nbogus = 1\n", "unknown key"),
        (GOOD.replace("duration_s = 5.0", "duration_s = -5.0"), "duration_s"),
        (GOOD.replace('["roll"]', '["spin"]'), "commanded_axes"),
        (GOOD.replace("[0, 0, 0, 10, 0, 0]", "[0, 0, 10]"), r":7: \[reference\]: pose_m_deg must be a list of 6 finite numbers"),
        (GOOD + '\n[[uncertainty_add]]\nkind = "Gremlin"\n', r":10: \[\[uncertainty_add\]\] 1: kind must be one of KinematicStep"),
        (GOOD + '\n[[uncertainty_add]]\nkind = "KinematicStep"\nvalue = [1, 2]\n', r":11: \[\[uncertainty_add\]\] 1: value must be a list of 6 numbers"),
        (GOOD.replace('"hold"', '"spiral"'), r":6: \[reference\]: kind must be one of hold, sinusoid, multisine, got 'spiral'"),
    ],
)
def test_bad_files(tmp_path, text, message):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    with pytest.raises(ScenarioError, match=message) as info:
        load_scenario(p)
    assert str(p) in str(info.value) and "\n" not in str(info.value)
