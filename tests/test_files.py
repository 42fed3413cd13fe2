"""smp_flightsim/files.py: the checked TOML table every input format reads through (one-line
errors naming the file, the line, the table and the key) and the file readers."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from smp_flightsim.files import Table, load_toml, read_toml


class FormatError(ValueError):
    """The error class a format hands the reader."""


TEXT = '''name = "m"
description = """two lines,
[mode]
signal = "not a header: inside a string"
"""
duration_s = 10.0
[initial]
altitude_ft = 4000.0
[[inputs]]
control = "rudder"
[[inputs]]
control = "aileron"
start_s = 1.0
[parameters]
wheel_slip = { distribution = "uniform", low = 0.0, high = 0.6 }
[mode]
signal = "beta"
'''


@pytest.fixture
def path(tmp_path: Path) -> Path:
    p = tmp_path / "f.toml"
    p.write_text(TEXT)
    return p


@pytest.fixture
def top(path: Path) -> Table:
    return read_toml(path, FormatError)


def message(call) -> str:
    with pytest.raises(FormatError) as info:
        call()
    text = str(info.value)
    assert "\n" not in text
    return text


def test_values_are_typed(top: Table):
    assert top.text("name") == "m" and top.number("duration_s", lo=1.0, hi=3600.0) == 10.0
    assert top.table("initial").number("altitude_ft") == 4000.0 and top.table("initial").number("heading_deg", 0.0) == 0.0
    assert [t.text("control") for t in top.tables("inputs")] == ["rudder", "aileron"]
    assert top.table("parameters").table("wheel_slip").text("distribution", choices=("uniform", "normal")) == "uniform"
    assert top.table("trim", optional=True).text("mode", "full") == "full" and top.tables("nothing") == []
    assert "name" in top and "speed" not in top


def test_errors_name_the_file_the_line_the_table_and_the_key(top: Table, path: Path):
    assert message(lambda: top.number("duration_s", hi=5.0)) == f"{path}:6: duration_s must be a finite number <= 5, got 10.0"
    assert message(lambda: top.table("initial").number("altitude_ft", lo=0.0, hi=100.0)).startswith(
        f"{path}:8: [initial]: altitude_ft must be a number in [0, 100], got 4000.0")
    assert message(lambda: top.tables("inputs")[1].number("start_s", above=1.0)).startswith(f"{path}:13: [[inputs]] 2: start_s")
    assert message(lambda: top.table("parameters").table("wheel_slip").number("high", hi=0.5)).startswith(
        f"{path}:15: [parameters.wheel_slip]: high must be")  # an inline table: its keys are on its line
    assert message(lambda: top.table("mode").text("signal", choices=("phi", "r"))).startswith(
        f"{path}:17: [mode]: signal must be one of phi, r, got 'beta'")  # the [mode] inside the string is no header


def test_missing_keys_say_what_was_expected_at_the_tables_line(top: Table, path: Path):
    assert message(lambda: top.text("aircraft")) == f"{path}: missing key 'aircraft' (a string)"
    assert message(lambda: top.table("initial").number("airspeed_kcas", lo=10.0, hi=1000.0)) == (
        f"{path}:7: [initial]: missing key 'airspeed_kcas' (a number in [10, 1000])")
    assert message(lambda: top.tables("inputs")[0].number("start_s")) == (
        f"{path}:9: [[inputs]] 1: missing key 'start_s' (a finite number)")
    assert message(lambda: top.table("perturbation")) == f"{path}: missing key 'perturbation' (a table [perturbation])"


def test_unknown_keys_are_named_with_the_known_ones(top: Table, path: Path):
    assert top.table("initial").only("altitude_ft", "airspeed_kcas").number("altitude_ft") == 4000.0
    assert message(lambda: top.table("initial", ("airspeed_kcas", "heading_deg"))) == (
        f"{path}:8: [initial]: unknown key 'altitude_ft' (known: airspeed_kcas, heading_deg)")
    assert message(lambda: top.tables("inputs", ("control",))) == (
        f"{path}:13: [[inputs]] 2: unknown key 'start_s' (known: control)")
    assert message(lambda: top.only("name", "description", "duration_s", "initial")).startswith(
        f"{path}:9: unknown keys 'inputs', 'parameters', 'mode' (known: name, description")


@pytest.mark.parametrize(
    ("value", "call", "expected"),
    [
        (True, lambda t: t.number("x"), "x must be a finite number, got True"),  # bool is not a number
        ("1", lambda t: t.number("x"), "x must be a finite number, got '1'"),
        (math.nan, lambda t: t.number("x", infinite=True), "x must be a number, got nan"),
        (math.inf, lambda t: t.number("x", lo=0.0), "x must be a finite number >= 0, got inf"),
        (-1.0, lambda t: t.number("x", above=0.0), "x must be a finite number > 0, got -1.0"),
        (5.0, lambda t: t.number("x", lo=0.0, below=5.0), "x must be a number in [0, 5), got 5.0"),
        (0, lambda t: t.number("x", above=0.0, hi=3600.0), "x must be a number in (0, 3600], got 0"),
        (2.0, lambda t: t.integer("x", lo=1, hi=9), "x must be a whole number in [1, 9], got 2.0"),
        (False, lambda t: t.integer("x"), "x must be a whole number, got False"),
        ([1, 2], lambda t: t.numbers("x", 3), "x must be a list of 3 finite numbers, got [1, 2]"),
        ([1, True, 3], lambda t: t.numbers("x", 3), "x must be a list of 3 finite numbers, got [1, True, 3]"),
        ([1, math.nan, 3], lambda t: t.numbers("x", 3, infinite=True), "x must be a list of 3 numbers, got [1, nan, 3]"),
        ([0.5, 2.0], lambda t: t.numbers("x", 2, lo=0.0, hi=1.0), "x must be a list of 2 numbers in [0, 1], got [0.5, 2.0]"),
        (3, lambda t: t.text("x"), "x must be a string, got 3"),
        ("c", lambda t: t.text("x", choices=("a", "b")), "x must be one of a, b, got 'c'"),
        (["a", ""], lambda t: t.texts("x"), "x must be a list of names, got ['a', '']"),
        (["a", "c"], lambda t: t.texts("x", choices=("a", "b")), "x: 'c' is not one of a, b"),
        (1, lambda t: t.flag("x"), "x must be true or false, got 1"),
        ([1], lambda t: t.table("x"), "x must be a table [x], got [1]"),
        ({"a": 1}, lambda t: t.tables("x"), "x must be an array of tables [[x]], got {'a': 1}"),
    ],
)
def test_wrong_values_are_refused_with_what_was_expected_and_found(value, call, expected):
    with pytest.raises(ValueError) as info:
        call(Table({"x": value}))
    assert str(info.value) == expected


def test_good_values_and_infinity_where_allowed():
    t = Table({"n": 3, "inf": math.inf, "v": [1, 2.5, -1], "w": 7, "s": ["a", "b"], "f": False})
    assert t.number("n", lo=3.0, hi=3.0) == 3.0 and isinstance(t.number("n"), float)
    assert t.number("inf", infinite=True) == math.inf and t.numbers("v", 3) == (1.0, 2.5, -1.0)
    assert t.integer("w", lo=0) == 7 and t.texts("s", choices=("a", "b", "c")) == ("a", "b") and t.flag("f") is False
    assert t.number("absent", 4.0) == 4.0 and t.numbers("absent", 2, (0.0, 0.0)) == (0.0, 0.0) and t.texts("absent", ()) == ()


def test_a_dict_has_no_file_and_nested_names_still_show():
    t = Table.of({"a": {"b": {"c": "x"}}, "items": [{"k": 1}]})
    assert Table.of(t) is t
    with pytest.raises(ValueError, match=r"^\[a\.b\]: c must be a finite number, got 'x'$"):
        t.table("a").table("b").number("c")
    with pytest.raises(ValueError, match=r"^\[\[items\]\] 1: unknown key 'k' \(known: j\)$"):
        t.tables("items", ("j",))
    with pytest.raises(ValueError, match=r"^a must be a list of names$"):
        raise t.error("a must be a list of names", "a")


def test_read_toml_names_the_file_and_the_line_of_a_syntax_error(tmp_path: Path):
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "m"\nduration_s = = 3\n')
    syntax = message(lambda: read_toml(bad, FormatError))
    assert syntax.startswith(f"{bad}: ") and "line 2" in syntax
    none = tmp_path / "none.toml"
    assert message(lambda: read_toml(none, FormatError)) == f"{none}: cannot read (No such file or directory)"
    binary = tmp_path / "b.toml"
    binary.write_bytes(b"\xff\xfe\x00")
    assert message(lambda: read_toml(binary, FormatError)) == f"{binary}: not a text file"


def test_load_toml_gives_every_error_the_files_name(tmp_path: Path):
    path = tmp_path / "f.toml"
    path.write_text("x = 1\n")

    def build(t: Table) -> float:
        if t.number("x") > 0:
            raise ValueError("Thing.x must be negative")  # a dataclass's own check
        return 0.0

    assert message(lambda: load_toml(path, FormatError, build)) == f"{path}: Thing.x must be negative"
    assert message(lambda: load_toml(path, FormatError, lambda t: t.text("x"))) == f"{path}:1: x must be a string, got 1"
    assert load_toml(path, FormatError, lambda t: t.integer("x")) == 1
