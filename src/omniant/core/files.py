"""The edge where omniant reads and writes files: bounded YAML input, strict JSON, outputs put in place whole.

Input: course and parameter files are read with :func:`read_text_capped` (at most ``MAX_FILE_BYTES``,
UTF-8) and parsed with :class:`PlainYamlLoader`, which refuses anchors and aliases (``&a`` / ``*a``:
a 410-byte document of nested aliases expands to billions of nodes) and nesting deeper than
``MAX_YAML_DEPTH``; every problem is a one-line ``ConfigError`` naming the file and line.

Output: :func:`strict_json` writes JSON every strict parser reads (no ``Infinity`` or ``NaN``: a
non-finite number becomes ``null``). :func:`staged_outputs` lets a command write its files in a
temporary folder beside their destination and moves each into place (``os.replace``, atomic on one
file system) only when all were written, so a failure midway leaves the previous files untouched
and no half-written file behind.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import re
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import yaml

from omniant.core.errors import ConfigError

MAX_FILE_BYTES = 1 << 20
"""Largest course or parameter file read (1 MiB): the shipped courses are about 3 kB."""

MAX_YAML_DEPTH = 32
"""Deepest nesting of collections accepted in a YAML document (a course needs 5)."""


def read_text_capped(path: str | Path, what: str, limit: int = MAX_FILE_BYTES) -> str:
    """The UTF-8 text of ``path``, refusing files over ``limit`` bytes; ``what`` names it in errors.

    Reads at most ``limit + 1`` bytes, so a huge file or an endless device costs nothing.
    """
    p = Path(path)
    try:
        with p.open("rb") as f:
            data = f.read(limit + 1)
    except FileNotFoundError:
        raise ConfigError(str(p), f"no such {what}") from None
    except OSError as e:
        raise ConfigError(str(p), f"cannot read the {what}: {e.strerror or e}") from None
    if len(data) > limit:
        raise ConfigError(str(p), f"the {what} is larger than the limit of {_size(limit)}; refused")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise ConfigError(str(p), f"the {what} is not UTF-8 text (byte {e.start})") from None


def _size(n: int) -> str:
    for unit, shift in (("MiB", 20), ("KiB", 10)):
        if n >= 1 << shift and n % (1 << shift) == 0:
            return f"{n >> shift} {unit}"
    return f"{n} bytes"


class PlainYamlLoader(yaml.SafeLoader):
    """PyYAML's safe loader without anchors, aliases or deep nesting.

    Raises ``yaml.MarkedYAMLError`` (with the line) on an anchor, an alias or nesting deeper than
    ``MAX_YAML_DEPTH``, and on a scalar Python cannot hold (a timestamp like ``2001-02-30``, an
    integer of more than 4300 digits), where the safe loader raises ``ValueError`` without a line.
    """

    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        self._depth = 0

    def compose_node(self, parent: yaml.Node | None, index: Any) -> yaml.Node | None:
        event = self.peek_event()  # type: ignore[no-untyped-call]
        if isinstance(event, yaml.AliasEvent):
            raise _marked(f"aliases (*{event.anchor}) are not allowed; write the value out", event)
        anchor = getattr(event, "anchor", None)
        if anchor is not None:
            raise _marked(f"anchors (&{anchor}) are not allowed; write each value out", event)
        self._depth += 1
        try:
            if self._depth > MAX_YAML_DEPTH:
                raise _marked(f"nesting deeper than {MAX_YAML_DEPTH} levels", event)
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def construct_object(self, node: yaml.Node, deep: bool = False) -> Any:
        try:
            return super().construct_object(node, deep)
        except (ValueError, OverflowError) as e:
            raise _marked(f"cannot read the value {node.value!r:.40}: {e}", node) from None


def _marked(problem: str, at: Any) -> yaml.MarkedYAMLError:
    """A PyYAML error for ``problem`` at the start of the event or node ``at``."""
    return yaml.MarkedYAMLError(problem=problem, problem_mark=at.start_mark)


def yaml_problem(e: yaml.YAMLError) -> str:
    """One line for a PyYAML error: what and, where known, ``at line L, column C``."""
    if isinstance(e, yaml.MarkedYAMLError):
        mark = e.problem_mark or e.context_mark
        at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        return " ".join(p for p in (e.context, e.problem) if p) + at
    return " ".join(str(e).split())


def load_yaml(text: str, where: str, what: str = "YAML") -> Any:
    """``text`` parsed by :class:`PlainYamlLoader`; errors are ``ConfigError(where, ...)`` naming the line."""
    loader = PlainYamlLoader(text)
    try:
        return loader.get_single_data()
    except yaml.YAMLError as e:
        raise ConfigError(where, f"not valid {what}: {yaml_problem(e)}") from None
    finally:
        loader.dispose()


def finite_or_none(obj: Any) -> Any:
    """``obj`` with every non-finite float (``inf``, ``nan``) replaced by ``None``, recursively."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: finite_or_none(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [finite_or_none(v) for v in obj]
    return obj


def strict_json(obj: Any, indent: int | None = 2) -> str:
    """JSON text of ``obj`` that strict parsers accept: non-finite numbers are written as ``null``."""
    return json.dumps(finite_or_none(obj), indent=indent, allow_nan=False) + "\n"


@contextlib.contextmanager
def staged_outputs(out_dir: Path) -> Iterator[Path]:
    """A fresh temporary folder inside ``out_dir`` to write into; on success every file in it moves
    to the same relative place under ``out_dir`` (replacing an older one), on any failure none does.

    ``out_dir`` and its parents are created if missing (and ``out_dir`` removed again on failure if
    it was created here and is still empty). The temporary folder is always removed.
    """
    created = not out_dir.exists()
    out_dir.mkdir(parents=True, exist_ok=True)
    stage = Path(tempfile.mkdtemp(dir=out_dir, prefix=".omniant-partial-"))
    try:
        yield stage
        files = sorted(p for p in stage.rglob("*") if p.is_file())
        for src in files:
            dest = out_dir / src.relative_to(stage)
            dest.parent.mkdir(parents=True, exist_ok=True)
            os.replace(src, dest)
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        if created:
            with contextlib.suppress(OSError):
                out_dir.rmdir()
        raise
    shutil.rmtree(stage, ignore_errors=True)


def check_output_dir(path: Path, where: str) -> None:
    """Refuse, before any work, an output folder that cannot be created or written: ``path`` is an
    existing file, or its nearest existing ancestor is not a writable folder."""
    if path.exists() and not path.is_dir():
        raise ConfigError(where, f"{path} exists and is not a folder")
    check_creatable(path, where)


def check_output_file(path: Path, where: str) -> None:
    """Refuse, before any work, an output file that cannot be written: ``path`` is a folder, or its
    folder is missing or not writable."""
    if path.is_dir():
        raise ConfigError(where, f"{path} is a folder, not a file")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise ConfigError(where, f"the folder {parent} does not exist")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise ConfigError(where, f"the folder {parent} is not writable")


def check_creatable(path: Path, where: str) -> None:
    """``path`` exists as a writable folder, or its nearest existing ancestor is one (so ``mkdir -p``
    can create it)."""
    p = path.absolute()
    while not p.exists():
        p = p.parent
    if not p.is_dir():
        raise ConfigError(where, f"cannot create {path}: {p} is a file")
    if not os.access(p, os.W_OK | os.X_OK):
        raise ConfigError(where, f"cannot write into {p}")


class YamlLines:
    """The 1-based line of each field path (``a.b[2].c``) of a YAML node tree (``PlainYamlLoader``'s
    nodes), for errors that name where a field is; a key repeated in one mapping (which YAML would
    keep, the last, silently) is a ``ConfigError`` at ``"<label>: <path>"``."""

    def __init__(self, node: yaml.Node | None, label: str) -> None:
        self.label = label
        self.lines: dict[str, int] = {}
        if node is not None:
            self._index(node, "")

    def _index(self, node: yaml.Node, path: str) -> None:
        self.lines.setdefault(path, node.start_mark.line + 1)
        if isinstance(node, yaml.MappingNode):
            seen: set[str] = set()
            for key, value in node.value:
                sub = f"{path}.{key.value}" if path else str(key.value)
                if sub in seen:
                    where, line = f"{self.label}: {sub}", key.start_mark.line + 1
                    raise ConfigError(where, f"duplicate key (line {line})")
                seen.add(sub)
                self.lines[sub] = key.start_mark.line + 1
                self._index(value, sub)
        elif isinstance(node, yaml.SequenceNode):
            for i, item in enumerate(node.value):
                self._index(item, f"{path}[{i}]")

    def line(self, path: str) -> int | None:
        """The line of ``path``, or of its nearest ancestor that has one (None: none has)."""
        while path:
            if path in self.lines:
                return self.lines[path]
            parent = re.sub(r"(\.[^.\[]*|\[\d+\])$", "", path)
            path = "" if parent == path else parent
        return None
