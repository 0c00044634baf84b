"""Edges of the file layer the main tests leave open: exact limits and their wording, errors that
name the file, nesting counted per branch, one-line YAML problems, the exact JSON text, folders a
user cannot write into."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
import yaml

from omniant.core.errors import ConfigError
from omniant.core.files import (
    MAX_YAML_DEPTH,
    check_creatable,
    check_output_dir,
    check_output_file,
    load_yaml,
    read_text_capped,
    strict_json,
    yaml_problem,
)


@pytest.mark.parametrize(
    ("limit", "said"),
    [
        (0, "0 bytes"),
        (1536, "1536 bytes"),
        (2048, "2 KiB"),
        (1 << 20, "1 MiB"),
        (3 << 20, "3 MiB"),
        (1025, "1025 bytes"),
    ],
)
def test_the_size_limit_is_exact_and_said_in_the_largest_whole_unit(
    tmp_path: Path, limit: int, said: str
) -> None:
    f = tmp_path / "c.yaml"
    f.write_bytes(b"a" * limit)
    assert read_text_capped(f, "course", limit) == "a" * limit  # exactly the limit: read
    f.write_bytes(b"a" * (limit + 1))
    with pytest.raises(ConfigError) as e:
        read_text_capped(f, "course", limit)
    assert (e.value.where, e.value.message) == (
        str(f),
        f"the course is larger than the limit of {said}; refused",
    )


def test_an_endless_device_costs_only_the_limit() -> None:
    # the limit is on what is read, not on a size asked beforehand: /dev/zero has none and never ends
    with pytest.raises(
        ConfigError, match=r"^/dev/zero: the course is larger than the limit of 1 KiB; refused$"
    ):
        read_text_capped("/dev/zero", "course", 1024)


def test_read_errors_name_the_file(tmp_path: Path) -> None:
    missing = tmp_path / "nope.yaml"
    with pytest.raises(ConfigError) as e:
        read_text_capped(missing, "course file")
    assert (e.value.where, e.value.message) == (str(missing), "no such course file")
    with pytest.raises(ConfigError) as e:
        read_text_capped(tmp_path, "course file")  # a folder: the OS's reason, in words
    assert (e.value.where, e.value.message) == (str(tmp_path), "cannot read the course file: Is a directory")


def nested(depth: int, lead: str = "") -> str:
    """A flow sequence nested ``depth`` levels deep, each level starting with ``lead`` items."""
    return "[" * depth + "0" + "]" * depth if not lead else (f"[{lead}, " * depth + "0" + "]" * depth)


def test_nesting_is_counted_along_each_branch_not_per_document() -> None:
    # the bound is on nodes along one path (collections and the scalar at the end): 31 sequences
    # around a scalar are 32 nodes, accepted; 32 sequences around it are 33, refused
    assert load_yaml(nested(MAX_YAML_DEPTH - 1), "f.yaml") is not None
    with pytest.raises(
        ConfigError, match=r"^f\.yaml: not valid YAML: nesting deeper than 32 levels at line 1"
    ):
        load_yaml(nested(MAX_YAML_DEPTH), "f.yaml")
    # shallow siblings before the deep branch at every level: the count must come back to each
    # level's depth after a sibling, not to the top
    assert load_yaml(nested(MAX_YAML_DEPTH - 1, lead="1"), "f.yaml") is not None
    with pytest.raises(ConfigError, match="nesting deeper than 32 levels"):
        load_yaml(nested(MAX_YAML_DEPTH, lead="1"), "f.yaml")
    with pytest.raises(ConfigError, match="nesting deeper than 32 levels"):
        load_yaml(nested(MAX_YAML_DEPTH, lead="[1, [2]], {a: [3]}"), "f.yaml")


def test_a_yaml_problem_is_one_line_with_context_problem_and_place() -> None:
    with pytest.raises(yaml.MarkedYAMLError) as raw:
        yaml.load("a: [1, 2", Loader=yaml.SafeLoader)
    assert raw.value.context and raw.value.problem  # PyYAML's own words, both parts present
    with pytest.raises(ConfigError) as e:
        load_yaml("a: [1, 2", "f.yaml")
    assert e.value.message == f"not valid YAML: {raw.value.context} {raw.value.problem} at line 1, column 9"
    assert "\n" not in str(e.value)


def test_a_reader_error_is_one_line_too() -> None:
    with pytest.raises(yaml.reader.ReaderError) as raw:
        yaml.load("a: \x00", Loader=yaml.SafeLoader)
    text = yaml_problem(raw.value)
    assert "\n" not in text and text == " ".join(str(raw.value).split())
    assert text.startswith("unacceptable character #x0000: special characters are not allowed in ")


@pytest.mark.xfail(
    strict=True,
    raises=yaml.reader.ReaderError,
    reason="load_yaml builds its loader outside its try: a non-printable character (a NUL byte) in a "
    "course file escapes as a yaml ReaderError traceback (omniant run exits 1) instead of a one-line "
    "ConfigError (exit 2)",
)
def test_a_non_printable_character_in_a_file_is_a_one_line_config_error() -> None:
    with pytest.raises(ConfigError, match=r"^f\.yaml: not valid YAML: unacceptable character #x0000"):
        load_yaml("name: x\n\x00\n", "f.yaml")


def test_strict_json_text() -> None:
    doc = {"a": [1.0, float("inf")], "b": {"c": float("nan"), "d": 2}}
    assert (
        strict_json(doc)
        == '{\n  "a": [\n    1.0,\n    null\n  ],\n  "b": {\n    "c": null,\n    "d": 2\n  }\n}\n'
    )
    assert strict_json(doc, indent=None) == '{"a": [1.0, null], "b": {"c": null, "d": 2}}\n'


def as_a_user_who_cannot_write(monkeypatch: pytest.MonkeyPatch, folder: Path) -> None:
    """os.access as a non-root user sees it for ``folder``: readable, not writable (tests run as root,
    who may write anywhere)."""
    real = os.access

    def access(path: object, mode: int, **kwargs: object) -> bool:
        if Path(str(path)).absolute() == folder.absolute() and mode & os.W_OK:
            return False
        return real(path, mode)  # type: ignore[arg-type]

    monkeypatch.setattr(os, "access", access)


def test_a_folder_the_user_cannot_write_into_is_refused_naming_where(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    locked = tmp_path / "locked"
    locked.mkdir()
    check_output_file(locked / "r.json", "--out")  # writable for now
    check_creatable(locked / "new" / "deeper", "--out")
    as_a_user_who_cannot_write(monkeypatch, locked)
    with pytest.raises(ConfigError) as e:
        check_output_file(locked / "r.json", "--record")
    assert (e.value.where, e.value.message) == ("--record", f"the folder {locked} is not writable")
    with pytest.raises(ConfigError) as e:
        check_creatable(locked / "new" / "deeper", "--out")
    assert (e.value.where, e.value.message) == ("--out", f"cannot write into {locked.absolute()}")
    with pytest.raises(ConfigError, match=r"^--out: cannot write into "):
        check_output_dir(locked, "--out")
    check_output_file(tmp_path / "r.json", "--record")  # the folder beside it is fine


def test_a_bare_file_name_is_checked_in_the_current_folder(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    check_output_file(Path("r.json"), "--record")
    as_a_user_who_cannot_write(monkeypatch, tmp_path)
    with pytest.raises(ConfigError, match=r"^--record: the folder \. is not writable$"):
        check_output_file(Path("r.json"), "--record")
