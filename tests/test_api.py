"""The public API of ``import omniant`` (docs/api.md): cheap to import, every name documented and
typed, the same trial as ``omniant run``, seeds and overrides doing what they say, bad arguments
refused by name before anything runs, a figure that leaves the backend alone, and the page's
examples running as written."""

from __future__ import annotations

import importlib.util
import inspect
import json
import os
import re
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import omniant
from omniant.core.files import strict_json
from omniant.trials import api

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "api.md"
SHORT = {"loop.timeout_s": 6.0}
"""A 6 s trial on course 1: 60 control cycles, enough for seeds and settings to show."""


def _python(code: str, **env: str) -> str:
    out = subprocess.run(
        [sys.executable, "-c", code], env={**os.environ, **env}, capture_output=True, text=True, check=True
    )
    return out.stdout.strip()


def _arrays(trace: omniant.TrialTrace) -> dict[str, np.ndarray]:
    """Every array of a trace but the wall-clock cycle times."""
    return {
        name: value
        for name in trace.__dataclass_fields__
        if isinstance(value := getattr(trace, name), np.ndarray) and name != "cycle_time_s"
    }


# ------------------------------------------------------------------------------------------ surface


def test_import_omniant_loads_none_of_the_heavy_modules() -> None:
    probe = "import sys; print([m for m in ('numpy', 'matplotlib', 'numba') if m in sys.modules])"
    assert _python(f"import omniant; {probe}") == "[]"
    assert _python("import omniant, sys; print('matplotlib' in sys.modules)") == "False"
    # the probe sees an import when there is one: the first use of a name loads the trial machinery
    # (matplotlib only when a figure is drawn, numba at the first control cycle)
    assert _python(f"import omniant; omniant.plot; {probe}") == "['numpy']"


def test_every_public_name_resolves_and_has_a_docstring() -> None:
    assert omniant.__all__ == api.__all__
    assert set(omniant.__all__) <= set(dir(omniant))
    for name in omniant.__all__:
        obj = getattr(omniant, name)
        assert obj is getattr(api, name)
        assert (inspect.getdoc(obj) or "").strip(), f"omniant.{name} has no docstring"
    assert omniant.__version__
    with pytest.raises(AttributeError, match="no attribute 'simulate_everything'"):
        omniant.simulate_everything  # noqa: B018
    from omniant import trials  # a submodule still imports by name beside the lazy names

    assert trials.__name__ == "omniant.trials"


def test_the_surface_is_typed_for_mypy_strict(tmp_path: Path) -> None:
    """Code using the lazy names is checked as their real signatures: a correct use passes strict
    mypy, a wrong one is an error (it would not be if ``omniant.run_trial`` were an untyped
    ``__getattr__`` result)."""
    if importlib.util.find_spec("mypy") is None:
        pytest.skip("mypy is not installed")
    good = (
        "import omniant\nfrom matplotlib.figure import Figure\n"
        "course: omniant.Course = omniant.load_course('course1')\n"
        "result: omniant.TrialResult = omniant.run_trial(course, sensors='fusion', seed=3, "
        "overrides={'loop.timeout_s': 5.0})\n"
        "fig: Figure = omniant.plot(result)\n"
        "poses = result.trace.pose_true\n"
    )
    (tmp_path / "use.py").write_text(good + "omniant.run_trial(course, seed='3')\nomniant.plot(course)\n")
    cmd = [
        sys.executable,
        "-m",
        "mypy",
        "--strict",
        "--config-file",
        os.devnull,
        "--cache-dir",
        str(tmp_path / "c"),
    ]
    out = subprocess.run([*cmd, "use.py"], capture_output=True, text=True, cwd=tmp_path).stdout
    errors = [line for line in out.splitlines() if ": error:" in line]
    assert len(errors) == 2, out
    assert errors[0].startswith('use.py:7: error: Argument "seed" to "run_trial" has incompatible type "str"')
    assert errors[1].startswith('use.py:8: error: Argument 1 to "plot" has incompatible type "Course"')


# ------------------------------------------------------------------------------------------- trials


def test_the_same_seed_gives_the_same_trial_and_another_seed_another() -> None:
    course = omniant.load_course("course1")
    run = dict(sensors="fusion", plant="prototype", moving=True, overrides=SHORT)
    a = omniant.run_trial(course, seed=1, **run)
    b = omniant.run_trial(course, seed=1, **run)
    c = omniant.run_trial(course, seed=2, **run)
    arrays_a, arrays_b = _arrays(a.trace), _arrays(b.trace)
    assert {"pose_true", "pose_est", "cmd_velocity", "phys_pose", "phys_distance"} <= set(arrays_a)
    for name, value in arrays_a.items():
        assert np.array_equal(value, arrays_b[name]), name
    assert a.trace.mode == b.trace.mode
    assert {k: v for k, v in a.metrics.items() if k != "cycle_time_ms_median"} == {
        k: v for k, v in b.metrics.items() if k != "cycle_time_ms_median"
    }
    # the prototype's slip and missed counts and the sensors' noise are drawn from the seed
    assert a.trace.pose_true.shape == c.trace.pose_true.shape == (60, 3)
    assert not np.array_equal(a.trace.pose_true, c.trace.pose_true)
    assert not np.array_equal(a.trace.pose_est, c.trace.pose_est)


def test_run_trial_is_what_omniant_run_writes(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The CLI's result.json and the API's result.to_json(), configuration included, differ only in
    the wall-clock cycle time; planner, overrides and a parameter file take the same paths."""
    from omniant.cli import main

    params = tmp_path / "params.yaml"
    params.write_text("avoidance: {safety_margin_m: 0.02, n_candidates: 90}\n")
    argv = [
        "run", "course1", "--sensors", "fusion", "--moving", "--seed", "3", "--plant", "prototype",
        "--planner", "thesis", "--config", str(params), "--set", "avoidance.safety_margin_m=0.05",
        "--set", "loop.timeout_s=6", "--out", str(tmp_path / "cli"),
    ]  # fmt: skip
    assert main(argv) in (0, 1)
    capsys.readouterr()
    cli = json.loads((tmp_path / "cli" / "result.json").read_text())
    result = omniant.run_trial(
        "course1", sensors="fusion", moving=True, seed=3, plant="prototype", planner="thesis",
        config=params, overrides={"avoidance.safety_margin_m": 0.05, "loop.timeout_s": 6},
    )  # fmt: skip
    mine = json.loads(strict_json(result.to_json()))
    assert cli.pop("cycle_time_ms_median") > 0 and mine.pop("cycle_time_ms_median") > 0
    assert mine == cli
    avoidance = cli["config"]["avoidance"]
    assert (avoidance["safety_margin_m"], avoidance["n_candidates"]) == (0.05, 90)
    assert cli["config"]["navigation"]["planner"] == "thesis" and cli["control_cycles"] == 60


def test_an_override_changes_the_trial() -> None:
    course = omniant.load_course("course1")
    base = omniant.run_trial(course, seed=0, overrides=SHORT)
    wide = omniant.run_trial(course, seed=0, overrides={**SHORT, "avoidance.safety_margin_m": 0.3})
    assert base.config.avoidance.safety_margin_m != 0.3
    assert wide.config.avoidance.safety_margin_m == 0.3
    assert not np.array_equal(base.trace.pose_true, wide.trace.pose_true)
    assert not np.array_equal(base.trace.cmd_velocity, wide.trace.cmd_velocity)
    # the planner wins over an override of the same field, as --planner over --set
    over = {**SHORT, "navigation.planner": "reactive"}
    assert omniant.run_trial(course, planner="omniant", overrides=over).config.navigation.planner == "omniant"
    assert omniant.run_trial(course, overrides=over).config.navigation.planner == "reactive"


def test_the_result_is_frozen_down_to_its_arrays() -> None:
    result = omniant.run_trial("course1", overrides={"loop.timeout_s": 1.0})
    with pytest.raises(AttributeError):
        result.seed = 5  # type: ignore[misc]
    for trace in (result.trace, result.nominal):
        for name, value in _arrays(trace).items():
            with pytest.raises(ValueError, match="read-only"):
                value[...] = 0
            assert not value.flags.writeable, name


# ------------------------------------------------------------------------------------- bad arguments


BAD: list[tuple[str, dict[str, Any], str]] = [
    ("course", {"course": "cours1"}, "load_course: unknown course 'cours1' (did you mean 'course1'?)"),
    ("course file", {"course": "missing.yaml"}, "missing.yaml: no such course file"),
    ("sensors", {"sensors": "lidr"}, "sensors: unknown sensor set 'lidr'; known: lidar, radar, fusion"),
    ("plant", {"plant": "protoype"}, "plant: unknown plant preset 'protoype' (did you mean 'prototype'?)"),
    ("planner", {"planner": "omni"}, "planner: unknown planner 'omni' (did you mean 'omniant'?)"),
    ("seed", {"seed": -1}, "seed: a seed must be an integer in [0, 2**63), got -1"),
    ("seed type", {"seed": 1.5}, "seed: expected an integer seed, got 1.5"),
    ("moving", {"moving": "yes"}, "moving: expected True or False, got 'yes'"),
    ("key", {"overrides": {"margin": 0.1}}, "overrides['margin']: expected SECTION.FIELD, e.g. avoidance"),
    ("key type", {"overrides": {1: 0.1}}, "overrides[1]: expected a 'SECTION.FIELD' key"),
    (
        "field",
        {"overrides": {"avoidance.safety_margn_m": 0.1}},
        "overrides: avoidance.safety_margn_m: unknown parameter 'safety_margn_m' (did you mean "
        "'safety_margin_m'?)",
    ),
    (
        "section",
        {"overrides": {"avoidanc.safety_margin_m": 0.1}},
        "overrides: avoidanc: unknown section 'avoidanc' (did you mean 'avoidance'?)",
    ),
    (
        "bound",
        {"overrides": {"loop.physics_dt_s": 0.5}},
        "overrides: loop.physics_dt_s: 0.5 is above the maximum 0.1",
    ),
    (
        "type",
        {"overrides": {"avoidance.safety_margin_m": "0.1"}},
        "overrides: avoidance.safety_margin_m: expected a number, got '0.1'",
    ),
    (
        "relation",
        {"overrides": {"lidar.rate_hz": 20.0, "loop.physics_dt_s": 0.08}},
        "overrides: loop.physics_dt_s: 0.08 s is longer than the control period 1 / lidar.rate_hz = 0.05 s",
    ),
    ("mapping", {"overrides": [("loop.timeout_s", 1.0)]}, "overrides: expected a mapping of 'SECTION.FIELD'"),
    ("parameter file", {"config": "missing-params.yaml"}, "missing-params.yaml: no such parameter file"),
]


@pytest.mark.parametrize(("what", "kwargs", "message"), BAD, ids=[b[0] for b in BAD])
def test_a_bad_argument_is_one_line_naming_it_before_anything_runs(
    what: str, kwargs: dict[str, Any], message: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    def no_trial(*args: object, **kw: object) -> None:
        raise AssertionError("the trial ran")

    monkeypatch.setattr(api, "_run_trial", no_trial)
    course = kwargs.pop("course", "course1")
    with pytest.raises(omniant.ConfigError) as info:
        omniant.run_trial(course, **kwargs)
    text = str(info.value)
    assert text.startswith(message), text
    assert "\n" not in text
    assert isinstance(info.value, omniant.OmniantError)


class _ReachedError(Exception):
    pass


def test_good_arguments_reach_the_trial(monkeypatch: pytest.MonkeyPatch) -> None:
    """The stub of the table above itself: good arguments pass every check and reach the trial,
    as the command line gives them to it."""
    seen: dict[str, object] = {}

    def reach(course: omniant.Course, **kw: object) -> None:
        seen.update(kw, course=course.name)
        raise _ReachedError

    monkeypatch.setattr(api, "_run_trial", reach)
    with pytest.raises(_ReachedError):
        omniant.run_trial(
            "course1", sensors="radar", plant="prototype", planner="thesis", seed=7, moving=True,
            overrides={"avoidance.safety_margin_m": 0.1},
        )  # fmt: skip
    assert seen == {
        "course": "course1", "sensors": "radar", "moving": True, "seed": 7, "plant_preset": "prototype",
        "overrides": {"avoidance": {"safety_margin_m": 0.1}, "navigation": {"planner": "thesis"}},
    }  # fmt: skip
    assert type(seen["sensors"]) is str  # the name, as `omniant run` passes it (result.json's "sensors")


# ------------------------------------------------------------------------------------------- figure


def test_plot_returns_a_figure_and_leaves_the_backend_alone() -> None:
    """In a fresh process on the svg backend (the old figure code switched it to Agg)."""
    code = (
        "import sys, matplotlib; import omniant\n"
        "r = omniant.run_trial('course1', overrides={'loop.timeout_s': 1.0})\n"
        "fig = omniant.plot(r)\n"
        "print(type(fig).__module__, type(fig).__name__, matplotlib.get_backend(), len(fig.axes),"
        " 'matplotlib.pyplot' in sys.modules)\n"
    )
    assert _python(code, MPLBACKEND="svg").split() == ["matplotlib.figure", "Figure", "svg", "3", "False"]


def test_the_figure_is_the_png_omniant_run_writes(tmp_path: Path) -> None:
    from omniant.trials.plot import plot_trial
    from omniant.trials.trial import write_result

    result = omniant.run_trial("course1", plant="prototype", seed=4, moving=True, overrides=SHORT)
    _, png = write_result(result, tmp_path / "run")
    omniant.plot(result).savefig(tmp_path / "api.png", dpi=110)
    assert png.read_bytes() == (tmp_path / "api.png").read_bytes()
    fig = plot_trial(result, tmp_path / "direct.png")  # the callers' form: saves and returns it
    assert (tmp_path / "direct.png").read_bytes() == png.read_bytes() and len(fig.axes) == 3
    with pytest.raises(TypeError, match="plot needs the TrialResult of run_trial, got TrialTrace"):
        omniant.plot(result.trace)  # type: ignore[arg-type]


# --------------------------------------------------------------------------------------------- docs


def test_the_api_page_examples_run(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    text = DOC.read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert len(blocks) == 3
    monkeypatch.chdir(tmp_path)
    for i, block in enumerate(blocks):
        exec(compile(block, f"docs/api.md example {i + 1}", "exec"), {})
    assert (tmp_path / "trial.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    for name in omniant.__all__:
        assert f"`{name}" in text, f"docs/api.md does not name {name}"
    assert "(docs/api.md)" in (ROOT / "README.md").read_text()
