"""The file edge: plain YAML (no aliases, bounded size and depth), strict JSON, outputs put in place whole."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import pytest

from omniant.core.errors import ConfigError
from omniant.core.files import (
    MAX_FILE_BYTES,
    MAX_YAML_DEPTH,
    check_output_dir,
    check_output_file,
    finite_or_none,
    load_yaml,
    read_text_capped,
    staged_outputs,
    strict_json,
)

# nine levels of nine-fold aliases: 342 bytes that expand to 9**9 = 387 million strings
LAUGHS = "".join(
    [
        'a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]\n',
        *(
            f"{c}: &{c} [{','.join([f'*{p}'] * 9)}]\n"
            for p, c in zip("abcdefgh", "bcdefghi", strict=True)
        ),
    ]
)


def test_nested_aliases_are_refused_at_the_first_anchor() -> None:
    assert len(LAUGHS.encode()) == 342
    with pytest.raises(ConfigError) as e:
        load_yaml(LAUGHS, "lol.yaml")
    assert str(e.value) == (
        "lol.yaml: not valid YAML: anchors (&a) are not allowed; write each value out at line 1, column 4"
    )


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ("a: *b\n", "aliases (*b) are not allowed"),  # an alias is refused even without its anchor
        ("a: &x 1\n", "anchors (&x) are not allowed"),
        ("a: 2001-02-30\n", "cannot read the value '2001-02-30': day is out of range for month at line 1"),
        ("a: " + "9" * 5000 + "\n", "Exceeds the limit (4300 digits)"),
        ("a: " + "[" * (MAX_YAML_DEPTH + 1) + "]" * (MAX_YAML_DEPTH + 1), f"deeper than {MAX_YAML_DEPTH}"),
        ("a: [1, 2\n", "not valid YAML"),
        ("a: 1\n---\nb: 2\n", "expected a single document"),
    ],
)
def test_plain_yaml_errors_are_one_line_config_errors(text: str, fragment: str) -> None:
    with pytest.raises(ConfigError) as e:
        load_yaml(text, "f.yaml")
    assert fragment in str(e.value) and str(e.value).startswith("f.yaml: ")
    assert "\n" not in str(e.value)


def test_plain_yaml_reads_what_a_course_holds() -> None:
    depth_ok = "[" * (MAX_YAML_DEPTH - 1) + "]" * (MAX_YAML_DEPTH - 1)
    assert load_yaml(f"a: {{b: [1, 2.5, true, x]}}\nc: {depth_ok}\n", "f") == {
        "a": {"b": [1, 2.5, True, "x"]},
        "c": load_yaml(depth_ok, "f"),
    }
    assert load_yaml("", "f") is None


def test_read_text_capped_refuses_big_files_and_bad_bytes(tmp_path: Path) -> None:
    ok = tmp_path / "ok.yaml"
    ok.write_bytes(b"a" * MAX_FILE_BYTES)
    assert len(read_text_capped(ok, "course file")) == MAX_FILE_BYTES
    big = tmp_path / "big.yaml"
    big.write_bytes(b"a" * (MAX_FILE_BYTES + 1))
    with pytest.raises(ConfigError, match=r"big\.yaml: the course file is larger than the limit of 1 MiB"):
        read_text_capped(big, "course file")
    bad = tmp_path / "bad.yaml"
    bad.write_bytes(b"name: caf\xe9\n")
    with pytest.raises(ConfigError, match=r"bad\.yaml: the course file is not UTF-8 text \(byte 9\)"):
        read_text_capped(bad, "course file")
    with pytest.raises(ConfigError, match="no such parameter file"):
        read_text_capped(tmp_path / "nope.yaml", "parameter file")
    with pytest.raises(ConfigError, match="cannot read the parameter file"):
        read_text_capped(tmp_path, "parameter file")  # a folder


def test_strict_json_writes_null_for_non_finite_numbers() -> None:
    doc: dict[str, Any] = {"d": math.inf, "n": [math.nan, -math.inf, 1.5], "k": {"x": 2, "ok": True}}
    assert finite_or_none(doc) == {"d": None, "n": [None, None, 1.5], "k": {"x": 2, "ok": True}}

    def refuse(name: str) -> Any:
        raise ValueError(f"non-standard JSON constant {name}")

    assert json.loads(strict_json(doc), parse_constant=refuse) == finite_or_none(doc)
    with pytest.raises(ValueError, match="Infinity"):
        json.loads(json.dumps(doc), parse_constant=refuse)  # what plain json.dumps would have written


def test_staged_outputs_move_every_file_into_place_on_success(tmp_path: Path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (out / "old.txt").write_text("old")
    (out / "result.json").write_text("old result")
    with staged_outputs(out) as stage:
        assert stage.parent == out and stage.name.startswith(".omniant-partial-")
        (stage / "result.json").write_text("new result")
        (stage / "figures").mkdir()
        (stage / "figures" / "a.png").write_bytes(b"png")
        assert (out / "result.json").read_text() == "old result"  # nothing moves before the end
    assert (out / "result.json").read_text() == "new result"
    assert (out / "figures" / "a.png").read_bytes() == b"png"
    assert (out / "old.txt").read_text() == "old"  # other files are left alone
    assert sorted(p.name for p in out.iterdir()) == ["figures", "old.txt", "result.json"]


def test_staged_outputs_leave_the_old_files_on_failure(tmp_path: Path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (out / "result.json").write_text("old result")
    with pytest.raises(RuntimeError, match="midway"), staged_outputs(out) as stage:
        (stage / "result.json").write_text("new res")
        raise RuntimeError("the figure failed midway")
    assert (out / "result.json").read_text() == "old result"
    assert [p.name for p in out.iterdir()] == ["result.json"]  # no temporary folder left
    fresh = tmp_path / "new" / "deeper"
    with pytest.raises(KeyboardInterrupt), staged_outputs(fresh):
        raise KeyboardInterrupt
    assert not fresh.exists()  # created for the outputs, removed again when none came


def test_output_paths_are_checked_before_any_work(tmp_path: Path) -> None:
    a_file = tmp_path / "f"
    a_file.write_text("x")
    with pytest.raises(ConfigError, match=r"^--out: .*/f exists and is not a folder$"):
        check_output_dir(a_file, "--out")
    with pytest.raises(ConfigError, match=r"^--out: cannot create .*/f/sub: .*/f is a file$"):
        check_output_dir(a_file / "sub", "--out")
    check_output_dir(tmp_path / "new" / "deeper", "--out")  # creatable
    check_output_dir(tmp_path, "--out")
    with pytest.raises(ConfigError, match=r"^--record: .* is a folder, not a file$"):
        check_output_file(tmp_path, "--record")
    with pytest.raises(ConfigError, match=r"^--record: the folder .*/missing does not exist$"):
        check_output_file(tmp_path / "missing" / "run.mcap", "--record")
    check_output_file(tmp_path / "run.mcap", "--record")
    check_output_file(a_file, "--record")  # an existing file may be replaced (when the run is done)
