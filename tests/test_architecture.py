"""The import graph: the arrows of docs/architecture.md hold, and no packages import each other in a cycle.

Every ``import`` of every module under ``src/omniant`` counts, including those inside functions (a
lazy import is still an arrow). A package may import only the packages its row allows; emulator
modules of ``drivers`` may also use ``sim`` (they produce device bytes from the simulated world).
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "omniant"

LIBRARY = ("core", "robot", "perception", "avoidance", "control", "sim", "trials", "drivers", "runtime")
ALLOWED: dict[str, set[str]] = {
    "core": set(),
    "robot": {"core"},
    "perception": {"core"},
    "avoidance": {"core"},
    "control": {"core", "robot", "perception", "avoidance"},
    "sim": {"core", "robot"},
    "trials": {"core", "robot", "perception", "avoidance", "control", "sim"},
    "drivers": {"core", "robot"},
    "runtime": {"core", "robot", "control", "drivers"},
    "emulation": {"core", "robot", "control", "drivers", "runtime", "sim", "trials"},
    "nodes": {*LIBRARY, "emulation"},
    "commands": {*LIBRARY, "emulation", "nodes"},
    "cli": {*LIBRARY, "emulation", "nodes", "commands"},
}
EMULATOR_EXTRA = {"sim"}
"""``drivers/*_emulator.py`` may use the simulator (DESIGN.md: "emulators: sim")."""


def _package(path: Path) -> str:
    rel = path.relative_to(SRC)
    if len(rel.parts) == 1:  # omniant/cli.py, __main__.py, __init__.py: the command's layer
        return "cli"
    return rel.parts[0]


def _is_module(name: str) -> bool:
    return (SRC / name).is_dir() or (SRC / f"{name}.py").is_file()


def _imports(path: Path) -> Iterator[tuple[int, str]]:
    """``(line, imported omniant package)`` of every import in the module, at any depth."""
    tree = ast.parse(path.read_text(), str(path))
    for node in ast.walk(tree):
        names: list[str] = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [node.module]
            if node.module == "omniant":  # ``from omniant import x``: x a module, or a name of __init__
                names = [f"omniant.{a.name}" for a in node.names if _is_module(a.name)]
        for name in names:
            parts = name.split(".")
            if parts[0] == "omniant" and len(parts) > 1:
                yield node.lineno, parts[1]


def _graph() -> dict[str, dict[str, list[str]]]:
    """package -> imported package -> ["file:line", ...]."""
    graph: dict[str, dict[str, list[str]]] = {}
    for path in sorted(SRC.rglob("*.py")):
        src = _package(path)
        for line, target in _imports(path):
            dst = "cli" if target in ("cli", "__main__") else target
            if dst != src:
                where = f"{path.relative_to(SRC.parent)}:{line}"
                graph.setdefault(src, {}).setdefault(dst, []).append(where)
    return graph


def test_every_package_has_a_row() -> None:
    packages = {p.name for p in SRC.iterdir() if p.is_dir() and (p / "__init__.py").exists()}
    assert packages | {"cli"} == set(ALLOWED)


def test_imports_follow_the_arrows() -> None:
    wrong = []
    for src, targets in _graph().items():
        for dst, places in targets.items():
            for place in places:
                emulator = src == "drivers" and place.split(":")[0].endswith("_emulator.py")
                if dst not in ALLOWED[src] | (EMULATOR_EXTRA if emulator else set()):
                    wrong.append(f"{place}: {src} imports {dst}")
    assert not wrong, "\n".join(wrong)


def test_no_import_cycles_between_packages() -> None:
    graph = {src: set(t) for src, t in _graph().items()}

    def reach(start: str) -> set[str]:
        seen, todo = set(), [start]
        while todo:
            for nxt in graph.get(todo.pop(), ()):
                if nxt not in seen:
                    seen.add(nxt)
                    todo.append(nxt)
        return seen

    cycles = sorted(p for p in graph if p in reach(p))
    assert not cycles, f"packages on an import cycle: {cycles}"


@pytest.mark.parametrize(
    ("source", "expect"),
    [
        ("from omniant.sim.plant import Plant\n", ("sim", 1)),
        ("def f():\n    from omniant.nodes import graph\n", ("nodes", 2)),
        ("import omniant.trials.runner as r\n", ("trials", 1)),
        ("from omniant import cli\n", ("cli", 1)),
    ],
)
def test_the_checker_sees_every_kind_of_import(tmp_path: Path, source: str, expect: tuple[str, int]) -> None:
    """The checker itself: a lazy import inside a function is an arrow too."""
    f = tmp_path / "m.py"
    f.write_text(source)
    assert [(t, n) for n, t in _imports(f)] == [expect]
