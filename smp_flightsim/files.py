"""Files in and out: TOML inputs read into checked tables, and files written whole or not at all
(the run log's sidecar, the campaign's and the report's results).

Every input format (maneuvers, scenarios, campaigns, washout overrides and the uncertainty
components inside scenarios) is read by `load_toml` and looked at through `Table`: a view of one
table that knows its file, its name and, from the file's text, the line of each key, refuses
unknown keys and gives typed values, each problem one line naming the file, the line, the table
and the key. The format's own code then converts units, checks rules between fields and builds
its frozen dataclass, whose `__post_init__` keeps its checks (their errors gain the file's name).

No library: msgspec's typed decoding would need a Struct schema per format, a second typed copy
of every dataclass in the file's units (ft, deg) beside the SI one, while the unit conversion, the
cross-field rules and the dataclasses' checks would stay by hand; its errors name a key path but
no line. Getters on a view keep one definition of each format: the code that builds its object.
"""

from __future__ import annotations

import math
import os
import re
import tomllib
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any, TypeVar

T = TypeVar("T")
_HEADER = re.compile(r"""\s*(\[\[?)([\w.\-\s"']+)\]\]?\s*(?:#.*)?$""")


def _described(noun: str, lo: float | None, hi: float | None, above: float | None = None, below: float | None = None,
               infinite: bool = True) -> str:  # fmt: skip
    """A number's kind and range in words: "number in [0, 1)", "finite number > 0" (inclusive lo and
    hi, exclusive above and below; "finite" where infinity is refused and no range says so)."""
    start = (above, "(") if above is not None else (lo, "[")
    end = (below, ")") if below is not None else (hi, "]")
    if start[0] is not None and end[0] is not None:
        return f"{noun} in {start[1]}{start[0]:g}, {end[0]:g}{end[1]}"
    kind = f"{'' if infinite else 'finite '}{noun}"
    if start[0] is not None:
        return f"{kind} {'>' if above is not None else '>='} {start[0]:g}"
    if end[0] is not None:
        return f"{kind} {'<' if below is not None else '<='} {end[0]:g}"
    return kind


def _structure(lines: Sequence[str]) -> tuple[list[tuple[str, bool, int]], list[bool]]:
    """The file's table headers in order, (dotted name, array of tables, line index), and for each
    line whether it is TOML structure (not inside a multi-line string)."""
    headers, code, in_string = [], [], False
    for i, line in enumerate(lines):
        code.append(not in_string)
        if not in_string and (m := _HEADER.match(line)):
            headers.append((".".join(p.strip().strip("\"'") for p in m[2].split(".")), m[1] == "[[", i))
        if (line.count('"""') + line.count("'''")) % 2:
            in_string = not in_string
    return headers, code


class Table:
    """One table of a TOML file: its keys refused unless known (`only`), its values typed (`number`,
    `integer`, `numbers`, `text`, `texts`, `flag`, `table`, `tables`), every problem the error
    class's one line `FILE:LINE: NAME: message` (`error`). NAME is "" for the file's top level,
    "[initial]", "[parameters.wheel_slip]" or "[[inputs]] 2"; LINE is found in the file's text
    (the key's line in this table, else the table's own), when the table has it."""

    def __init__(self, data: Mapping[str, Any], error: type[ValueError] = ValueError, file: str | Path = "", text: str = "") -> None:
        self.data, self._error, self._file, self._text = data, error, str(file), text
        self.name, self._path, self._item = "", "", 0
        self._parent: Table | None = None
        self._key = ""

    @staticmethod
    def of(d: Mapping[str, Any] | Table) -> Table:
        """d itself if a Table, else a view of the parsed dict d (no file: errors are ValueError)."""
        return d if isinstance(d, Table) else Table(d)

    def __contains__(self, key: str) -> bool:
        return key in self.data

    def error(self, message: str, key: str | None = None) -> ValueError:
        """The one-line error of `message` about this table, at the line of `key` (else of the table)."""
        line = self._line(key)
        where = f"{self._file}:{line}" if line and self._file else self._file
        return self._error(": ".join(s for s in (where, self.name, message) if s))

    def only(self, *keys: str) -> Table:
        """This table, refusing keys other than `keys` (one error naming them and the known ones)."""
        unknown = [k for k in self.data if k not in keys]
        if unknown:
            s = "s" if len(unknown) > 1 else ""
            raise self.error(f"unknown key{s} {', '.join(map(repr, unknown))} (known: {', '.join(keys)})", unknown[0])
        return self

    def number(self, key: str, default: float | None = None, lo: float | None = None, hi: float | None = None, *,
               above: float | None = None, below: float | None = None, infinite: bool = False) -> float:  # fmt: skip
        """The number at `key` as a float (`default` when absent; None: required) within [lo, hi] and
        (above, below); bool is no number, NaN never one, infinity only when `infinite`."""
        expected = f"a {_described('number', lo, hi, above, below, infinite)}"
        if key not in self.data:
            return float(self._missing(key, default, expected))
        v = self.data[key]
        if not self._is_number(v, lo, hi, above, below, infinite):
            raise self.error(f"{key} must be {expected}, got {v!r}", key)
        return float(v)

    def integer(self, key: str, default: int | None = None, lo: int | None = None, hi: int | None = None) -> int:
        """The whole number at `key` (`default` when absent; None: required) within [lo, hi]."""
        expected = f"a {_described('whole number', lo, hi)}"
        if key not in self.data:
            return self._missing(key, default, expected)
        v = self.data[key]
        if not (isinstance(v, int) and not isinstance(v, bool) and (lo is None or v >= lo) and (hi is None or v <= hi)):
            raise self.error(f"{key} must be {expected}, got {v!r}", key)
        return v

    def numbers(self, key: str, n: int, default: tuple[float, ...] | None = None, lo: float | None = None, hi: float | None = None, *,
                infinite: bool = False) -> tuple[float, ...]:  # fmt: skip
        """The list of n numbers at `key` as floats (`default` when absent; None: required), each as `number` checks it."""
        expected = f"a list of {n} {_described('numbers', lo, hi, infinite=infinite)}"
        if key not in self.data:
            return self._missing(key, default, expected)
        v = self.data[key]
        if not (isinstance(v, (list, tuple)) and len(v) == n and all(self._is_number(x, lo, hi, None, None, infinite) for x in v)):
            raise self.error(f"{key} must be {expected}, got {v!r}", key)
        return tuple(float(x) for x in v)

    def text(self, key: str, default: str | None = None, choices: Iterable[str] | None = None) -> str:
        """The string at `key` (`default` when absent; None: required), one of `choices` if given."""
        options = None if choices is None else tuple(choices)
        expected = "a string" if options is None else f"one of {', '.join(options)}"
        if key not in self.data:
            return self._missing(key, default, expected)
        v = self.data[key]
        if not isinstance(v, str) or (options is not None and v not in options):
            raise self.error(f"{key} must be {expected}, got {v!r}", key)
        return v

    def texts(self, key: str, default: tuple[str, ...] | None = None, choices: Iterable[str] | None = None) -> tuple[str, ...]:
        """The list of non-empty strings at `key` (`default` when absent; None: required), each one of `choices` if given."""
        options = None if choices is None else tuple(choices)
        expected = "a list of names" if options is None else f"a list of names from {', '.join(options)}"
        if key not in self.data:
            return self._missing(key, default, expected)
        v = self.data[key]
        if not (isinstance(v, list) and all(isinstance(x, str) and x for x in v)):
            raise self.error(f"{key} must be {expected}, got {v!r}", key)
        if options is not None and (bad := [x for x in v if x not in options]):
            raise self.error(f"{key}: {bad[0]!r} is not one of {', '.join(options)}", key)
        return tuple(v)

    def flag(self, key: str, default: bool | None = None) -> bool:
        """The boolean at `key` (`default` when absent; None: required)."""
        if key not in self.data:
            return self._missing(key, default, "true or false")
        v = self.data[key]
        if not isinstance(v, bool):
            raise self.error(f"{key} must be true or false, got {v!r}", key)
        return v

    def table(self, key: str, keys: Iterable[str] | None = None, optional: bool = False) -> Table:
        """The table at `key` ([key]; an empty one when absent and `optional`), refusing keys other than `keys` if given."""
        path = f"{self._path}.{key}" if self._path else key
        if key not in self.data and not optional:
            raise self.error(f"missing key {key!r} (a table [{path}])")
        v = self.data.get(key, {})
        if not isinstance(v, dict):
            raise self.error(f"{key} must be a table [{path}], got {v!r}", key)
        child = self._child(v, key, f"[{path}]", path, 0)
        return child if keys is None else child.only(*keys)

    def tables(self, key: str, keys: Iterable[str] | None = None) -> list[Table]:
        """The array of tables at `key` ([[key]]; empty when absent), each named "[[key]] i" (from 1)
        and refusing keys other than `keys` if given."""
        path = f"{self._path}.{key}" if self._path else key
        v = self.data.get(key, [])
        if not (isinstance(v, list) and all(isinstance(x, dict) for x in v)):
            raise self.error(f"{key} must be an array of tables [[{path}]], got {v!r}", key)
        items = [self._child(x, key, f"[[{path}]] {i}", path, i) for i, x in enumerate(v, start=1)]
        return items if keys is None else [t.only(*keys) for t in items]

    def _child(self, data: dict[str, Any], key: str, name: str, path: str, item: int) -> Table:
        child = Table(data, self._error, self._file, self._text)
        child.name, child._path, child._item, child._parent, child._key = name, path, item, self, key
        return child

    def _missing(self, key: str, default: T | None, expected: str) -> T:
        if default is None:
            raise self.error(f"missing key {key!r} ({expected})")
        return default

    @staticmethod
    def _is_number(v: Any, lo: float | None, hi: float | None, above: float | None, below: float | None, infinite: bool) -> bool:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or math.isnan(v) or (math.isinf(v) and not infinite):
            return False
        return (lo is None or v >= lo) and (hi is None or v <= hi) and (above is None or v > above) and (below is None or v < below)

    def _line(self, key: str | None) -> int | None:
        """The line (from 1) of `key` in this table, else of this table itself; None without the text."""
        if not self._text:
            return None
        lines = self._text.splitlines()
        headers, code = _structure(lines)
        start = self._header(headers)  # -1: the top level, None: no header (an inline table)
        if key is not None and start is not None:
            end = next((i for _, _, i in headers if i > start), len(lines))
            k = re.escape(key)
            defines = re.compile(rf"\s*(?:{k}|\"{k}\"|'{k}')\s*[=.]")
            found = next((i for i in range(start + 1, end) if code[i] and defines.match(lines[i])), None)
            if found is not None:
                return found + 1
        if key is not None:
            sub = f"{self._path}.{key}" if self._path else key
            found = next((i for path, _, i in headers if path == sub), None)
            if found is not None:
                return found + 1
        if start is not None and start >= 0:
            return start + 1
        return self._parent._line(self._key) if self._parent is not None else None

    def _header(self, headers: list[tuple[str, bool, int]]) -> int | None:
        """The line index of this table's header (-1 for the top level; None if it has none)."""
        if not self._path:
            return -1
        mine = [i for path, array, i in headers if path == self._path and array == bool(self._item)]
        n = max(self._item, 1)
        return mine[n - 1] if len(mine) >= n else None


def read_toml(path: Path, error: type[ValueError]) -> Table:
    """The file's top-level table; `error` naming the file (and the line, for a syntax error) when it cannot be read."""
    try:
        text = path.read_text()
        return Table(tomllib.loads(text), error, path, text)
    except OSError as exc:
        raise error(f"{path}: cannot read ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise error(f"{path}: not a text file") from None
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{path}: {exc}") from None


def load_toml(path: Path, error: type[ValueError], build: Callable[[Table], T]) -> T:
    """build(the file's top-level table); `error` naming the file on any problem (any other
    ValueError of build, a dataclass's own check, gains the file's name)."""
    table = read_toml(path, error)
    try:
        return build(table)
    except error:
        raise
    except ValueError as exc:
        raise error(f"{path}: {exc}") from None


def write_atomic(path: Path, data: str | bytes) -> None:
    """Write `data` to `path` through a temporary file beside it replaced in one step, so a reader
    (or a second Ctrl-C) never sees half a file."""
    tmp = path.with_name(path.name + ".tmp")
    if isinstance(data, bytes):
        tmp.write_bytes(data)
    else:
        tmp.write_text(data)
    os.replace(tmp, path)
