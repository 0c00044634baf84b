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

LIBRARY = (
    "core", "robot", "perception", "avoidance", "navigation", "control", "sim", "trials", "drivers",
    "runtime",
)  # fmt: skip
ALLOWED: dict[str, set[str]] = {
    "core": set(),
    "robot": {"core"},
    "perception": {"core"},
    "avoidance": {"core"},
    "navigation": {"core"},
    "control": {"core", "robot", "perception", "avoidance", "navigation"},
    "sim": {"core", "robot"},
    "trials": {"core", "robot", "perception", "avoidance", "navigation", "control", "sim"},
    "drivers": {"core", "robot"},
    "runtime": {"core", "robot", "control", "drivers"},
    "emulation": {"core", "robot", "control", "drivers", "runtime", "sim", "trials"},
    "rosio": set(LIBRARY),  # omniant's types as ROS 2 messages, transports, MCAP, the Foxglove server
    "graph": {*LIBRARY, "emulation", "rosio"},  # the nodes, launch, live publishing, goals
    "logs": {*LIBRARY, "rosio"},  # replay, compare: analysis of recorded runs
    "commands": {*LIBRARY, "emulation", "rosio", "graph", "logs"},
    "cli": {*LIBRARY, "emulation", "rosio", "graph", "logs", "commands"},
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


SPLIT_BY_ROLE = ("rosio", "graph", "logs")
"""The packages ``nodes`` was split into (docs/architecture.md): no module cycles inside them either."""


def _module_cycles(root: Path, package: str) -> list[str]:
    """Modules of ``root/package`` on an import cycle with other modules of it (lazy imports count)."""
    modules = {f"omniant.{package}.{p.stem}": p for p in sorted((root / package).glob("*.py"))}
    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        found: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                found |= {a.name for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                found |= {node.module} | {f"{node.module}.{a.name}" for a in node.names}
        graph[name] = (found & set(modules)) - {name}

    def reach(start: str) -> set[str]:
        seen, todo = set(), [start]
        while todo:
            for nxt in graph[todo.pop()]:
                if nxt not in seen:
                    seen.add(nxt)
                    todo.append(nxt)
        return seen

    return sorted(m for m in graph if m in reach(m))


@pytest.mark.parametrize("package", SPLIT_BY_ROLE)
def test_no_import_cycles_between_modules_of_a_role(package: str) -> None:
    assert not _module_cycles(SRC, package)


def test_the_module_cycle_check_sees_a_lazy_cycle(tmp_path: Path) -> None:
    """The checker itself: a cycle closed by an import inside a function is found, its modules named."""
    pkg = tmp_path / "p"
    pkg.mkdir()
    (pkg / "a.py").write_text("from omniant.p.b import x\n")
    (pkg / "b.py").write_text("def f():\n    from omniant.p import a\n")
    (pkg / "c.py").write_text("import omniant.p.a\n")
    assert _module_cycles(tmp_path, "p") == ["omniant.p.a", "omniant.p.b"]


@pytest.mark.parametrize(
    ("source", "expect"),
    [
        ("from omniant.sim.plant import Plant\n", ("sim", 1)),
        ("def f():\n    from omniant.graph import nodes\n", ("graph", 2)),
        ("import omniant.trials.runner as r\n", ("trials", 1)),
        ("from omniant import cli\n", ("cli", 1)),
    ],
)
def test_the_checker_sees_every_kind_of_import(tmp_path: Path, source: str, expect: tuple[str, int]) -> None:
    """The checker itself: a lazy import inside a function is an arrow too."""
    f = tmp_path / "m.py"
    f.write_text(source)
    assert [(t, n) for n, t in _imports(f)] == [expect]


MAX_LINES = 400
"""Project rule: a file over about 400 lines says at its top why it must be."""


def _unjustified(root: Path) -> list[str]:
    """``"path: N lines"`` of every module under ``root`` over ``MAX_LINES`` lines whose module docstring
    does not say why ("over 400 lines", any case, anywhere in it)."""
    found = []
    for path in sorted(root.rglob("*.py")):
        text = path.read_text()
        n = len(text.splitlines())
        if n <= MAX_LINES:
            continue
        doc = ast.get_docstring(ast.parse(text, str(path))) or ""
        if "over 400 lines" not in " ".join(doc.lower().split()):
            found.append(f"{path.relative_to(root.parent)}: {n} lines")
    return found


def test_every_long_module_says_why_it_is_long() -> None:
    wrong = _unjustified(SRC)
    assert not wrong, (
        f"modules over {MAX_LINES} lines whose module docstring does not say why ('Over 400 lines"
        " because ...'):\n" + "\n".join(wrong)
    )


def test_the_length_check_sees_a_missing_reason(tmp_path: Path) -> None:
    """The checker itself: short modules need no reason, a long one without it is named, and every long
    module of the package is named once its reason is taken out."""
    import re

    pkg = tmp_path / "omniant"
    (pkg / "sub").mkdir(parents=True)
    body = "x = 1\n" * MAX_LINES
    (pkg / "short.py").write_text('"""Short."""\n' + "x = 1\n" * (MAX_LINES - 1))
    (pkg / "sub" / "why.py").write_text('"""Long.\n\n(Over 400\nlines: one protocol.)\n"""\n' + body)
    (pkg / "sub" / "none.py").write_text('"""Long, no reason."""\n' + body)
    (pkg / "bare.py").write_text(body + "y = 2\n")
    n = MAX_LINES + 1
    assert _unjustified(pkg) == [f"omniant/bare.py: {n} lines", f"omniant/sub/none.py: {n} lines"]

    real = tmp_path / "real" / "omniant"
    long_modules = []
    for path in sorted(SRC.rglob("*.py")):
        text = path.read_text()
        if len(text.splitlines()) > MAX_LINES:
            copy = real / path.relative_to(SRC)
            copy.parent.mkdir(parents=True, exist_ok=True)
            copy.write_text(re.sub(r"over(\s+)400(\s+)lines", r"long\1and\2long", text, flags=re.IGNORECASE))
            long_modules.append(f"omniant/{path.relative_to(SRC)}: {len(text.splitlines())} lines")
    assert long_modules and _unjustified(real) == long_modules
