"""``--executor dask://HOST:PORT``: a campaign on a Dask ``LocalCluster`` of two worker processes on
loopback gives the rows of a local run, also when a worker is killed mid-trial."""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path
from typing import Any

import pytest

from omniant.cli import main
from omniant.core.errors import ConfigError
from omniant.trials.campaign import run_campaign
from omniant.trials.executors import LocalExecutor
from omniant.trials.metrics import TIMING_KEYS
from omniant.trials.spec import parse_spec
from omniant.trials.store import DB_NAME, CampaignStore

distributed = pytest.importorskip("distributed", reason="the cluster extra (distributed) is not installed")

SPEC = """\
format: 1
name: on-dask
courses: [course1]
sensors: [lidar, radar]
plants: [ideal]
planners: [thesis]
set: {loop.timeout_s: 1.5}
seeds: 3
"""


def _strip(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    return [{k: v for k, v in r.items() if k not in TIMING_KEYS} for r in rows]


def test_a_campaign_on_a_local_dask_cluster_equals_the_local_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from omniant.trials.dask_executor import DaskExecutor

    spec_file = tmp_path / "spec.yaml"
    spec_file.write_text(SPEC)
    spec = parse_spec(SPEC, str(spec_file))
    local = run_campaign(spec, tmp_path / "local", LocalExecutor(1)).rows
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", scheduler_port=0,
        dashboard_address=None,
    ) as cluster:  # fmt: skip
        executor = DaskExecutor(cluster.scheduler_address)
        killed: list[int] = []

        def kill_a_busy_worker(row: dict[str, Any]) -> None:
            if killed:
                return
            pids = executor.client.run(os.getpid)  # worker address -> its process
            deadline = time.monotonic() + 10.0
            while time.monotonic() < deadline:
                busy = [w for w, keys in executor.client.processing().items() if keys and w in pids]
                if busy:
                    os.kill(pids[busy[0]], signal.SIGKILL)  # mid-trial: its running task is lost
                    killed.append(pids[busy[0]])
                    return
                time.sleep(0.01)

        try:
            assert "2 workers" in executor.description
            run = run_campaign(spec, tmp_path / "dask", executor, progress=kill_a_busy_worker)
        finally:
            executor.close()
        assert killed, "a worker was killed while it ran a trial"
        assert (run.planned, run.ran) == (6, 6)
        assert _strip(run.rows) == _strip(local), "every trial once, the lost one rerun, the same rows"
        with CampaignStore(tmp_path / "dask" / DB_NAME) as store:
            assert store.count() == 6

        host, port = cluster.scheduler_address.removeprefix("tcp://").rsplit(":", 1)
        out = tmp_path / "cli"
        argv = [
            "campaign",
            str(spec_file),
            "--out",
            str(out),
            "--executor",
            f"dask://{host}:{port}",
            "--quiet",
        ]
        assert main(argv) == 0
        assert "6 trials: ran 6 in" in capsys.readouterr().out
        with CampaignStore(out / DB_NAME) as store:
            assert _strip(store.rows([r["key"] for r in local])) == _strip(local)


def test_an_unreachable_scheduler_is_bad_input() -> None:
    from omniant.trials.dask_executor import DaskExecutor

    with pytest.raises(ConfigError, match=r"cannot reach the Dask scheduler at tcp://127\.0\.0\.1:9"):
        DaskExecutor("tcp://127.0.0.1:9", timeout_s=0.5)
