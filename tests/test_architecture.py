"""The house keeps the layering of docs/architecture.md: every import of the product's code (at the
top of a module or inside a function) goes to a room on a lower floor of `FLOORS`, or stays in its
own room; no module imports itself back through others; numba is imported only in `smp_flightsim.jit`."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# docs/architecture.md draws the same floors; a room imports only rooms on floors below its own
FLOORS: tuple[tuple[str, ...], ...] = (
    ("smp_flightsim", "smp_flightsim.files", "smp_flightsim.pool"),  # 0: the package's face and its two helpers
    ("smp_flightsim.jit", "smp_flightsim.realtime", "smp_flightsim.plots"),  # 1
    ("smp_flightsim.geometry",),  # 2
    ("aircraft",),  # 3
    ("cueing", "smp_flightsim.model"),  # 4
    ("smp_flightsim.control", "smp_flightsim.runlog"),  # 5
    ("smp_flightsim.closedloop",),  # 6
    ("smp_flightsim.paper", "smp_flightsim.hardware", "smp_flightsim.fidelity", "smp_flightsim.identify"),  # 7
    ("smp_flightsim.live", "smp_flightsim.campaign"),  # 8
    ("smp_flightsim.viewer",),  # 9
    ("smp_flightsim.commands",),  # 10
    ("launch", "bench"),  # 11
)
FLOOR = {room: k for k, rooms in enumerate(FLOORS) for room in rooms}


def room_of(module: str) -> str | None:
    """The room a dotted module belongs to: the longest room name it starts with (None: not ours)."""
    best = None
    for room in FLOOR:
        if (module == room or module.startswith(room + ".")) and (best is None or len(room) > len(best)):
            best = room
    return best


def modules() -> dict[str, Path]:
    found = {"launch": ROOT / "launch.py"}
    for top in ("smp_flightsim", "aircraft", "cueing", "bench"):
        for p in (ROOT / top).rglob("*.py"):
            rel = p.relative_to(ROOT).with_suffix("")
            parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
            found[".".join(parts)] = p
    return found


def imports(module: str, path: Path) -> list[tuple[str, int]]:
    """Every module this one imports (absolute names; a `from X import name` that names a module
    counts as that module), with its line."""
    package = module if path.name == "__init__.py" else module.rsplit(".", 1)[0]
    out = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out += [(a.name, node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(anchor + ([base] if base else []))
            out += [(f"{base}.{a.name}", node.lineno) for a in node.names]
    return out


def test_every_import_goes_down_the_floors():
    mods = modules()
    wrong = []
    for module, path in mods.items():
        here = room_of(module)
        assert here is not None, f"{path} is in no room of FLOORS"
        for target, line in imports(module, path):
            there = room_of(target)
            if there is None or there == here:
                continue
            if FLOOR[there] >= FLOOR[here]:
                wrong.append(f"{path.relative_to(ROOT)}:{line}: {here} (floor {FLOOR[here]}) imports {target} ({there}, floor {FLOOR[there]})")
    assert not wrong, "imports against docs/architecture.md:\n" + "\n".join(wrong)


def test_no_module_imports_itself_back():
    mods = modules()
    def module_of(target: str) -> str:  # `from X import name`: the module X.name, else X
        return target if target in mods else target.rsplit(".", 1)[0]

    graph = {m: {module_of(t) for t, _ in imports(m, p)} & mods.keys() - {m} for m, p in mods.items()}
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m: str) -> list[str] | None:
        state[m] = 1
        stack.append(m)
        for t in sorted(graph.get(m, ())):
            if state.get(t) == 1:
                return stack[stack.index(t):] + [t]
            if t not in state and (found := visit(t)):
                return found
        stack.pop()
        state[m] = 2
        return None

    for m in sorted(graph):
        if m not in state and (circle := visit(m)):
            raise AssertionError("an import circle: " + " -> ".join(circle))


def test_numba_is_imported_only_in_the_jit_room():
    outside = [f"{p.relative_to(ROOT)}:{line}" for m, p in modules().items() if room_of(m) != "smp_flightsim.jit"
               for t, line in imports(m, p) if t == "numba" or t.startswith("numba.")]  # fmt: skip
    assert not outside, "numba imported outside smp_flightsim/jit: " + ", ".join(outside)


def test_the_room_table_names_only_rooms_that_exist():
    mods = modules()
    for room in FLOOR:
        assert any(m == room or m.startswith(room + ".") for m in mods), f"FLOORS names {room}, which is not in the tree"
