"""Sweeps on a Ray cluster started here (Ray's local cluster, two CPUs): the same table as on
local workers, and a worker killed mid-sweep losing only its point."""

from __future__ import annotations

import os
import signal
import threading
import time
from pathlib import Path

import pytest
import ray

from wbcspec.sweep.design import load_sweep
from wbcspec.sweep.engines import LocalEngine, RayEngine
from wbcspec.sweep.run import run_sweep

# A Ray cluster starts for each test, and the sweeps simulate.
pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parent.parent
ELBOW = ROOT / "behaviors" / "paper" / "elbow_oscillation.yaml"

SWEEP = f"""\
sweep: {ELBOW}
parameters:
  - path: controller
    values: [dynamically_consistent, non_dynamically_consistent]
  - path: behaviors.left_elbow.gains.frequency
    values: [2.0, 4.0, 8.0]
  - path: duration
    values: [DURATION]
metrics: [behaviors.left_elbow.rms_error, behaviors.left_hand.max_error, diverged]
"""


@pytest.fixture(scope="module")
def cluster():
    # The workers import this tree (the one under test), not an installed copy.
    environment = {"PYTHONPATH": str(ROOT), "OPENBLAS_NUM_THREADS": "1"}
    ray.init(
        num_cpus=2,
        include_dashboard=False,
        logging_level="ERROR",
        log_to_driver=False,
        runtime_env={"env_vars": environment},
    )
    yield
    ray.shutdown()


def sweep_file(tmp_path: Path, duration: float) -> Path:
    path = tmp_path / "sweep.yaml"
    path.write_text(SWEEP.replace("DURATION", str(duration)))
    return path


def without_timing(rows):
    return [{k: v for k, v in row.items() if k != "wall_time_s"} for row in rows]


def test_the_same_sweep_gives_the_same_table_on_ray_and_on_local_workers(tmp_path, cluster):
    import pyarrow.parquet as pq

    sweep = load_sweep(sweep_file(tmp_path, 0.1))
    local = run_sweep(sweep, tmp_path / "local", LocalEngine(2))
    on_ray = run_sweep(sweep, tmp_path / "ray", RayEngine())
    assert {row["status"] for row in on_ray.rows} == {"ok"}
    local_table = pq.read_table(local.files["parquet"]).drop_columns(["wall_time_s"])
    ray_table = pq.read_table(on_ray.files["parquet"]).drop_columns(["wall_time_s"])
    assert ray_table.equals(local_table)
    assert len(ray_table) == 6


def _running_point_workers() -> list[int]:
    """Process ids of Ray workers running a point now (Ray titles them ray::run_point)."""
    found = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/cmdline", "rb") as stream:
                title = stream.read().split(b"\0")[0]
        except OSError:
            continue
        if title.startswith(b"ray::run_point"):
            found.append(int(entry))
    return found


def test_a_killed_ray_worker_loses_only_its_point_which_resume_reruns(tmp_path, cluster):
    sweep = load_sweep(sweep_file(tmp_path, 0.4))
    folder = tmp_path / "out"
    killed: list[int] = []
    stop = threading.Event()

    def kill_one_running_worker() -> None:
        while not stop.is_set() and not killed:
            workers = _running_point_workers()
            if workers:
                os.kill(workers[0], signal.SIGKILL)
                killed.append(workers[0])
            time.sleep(0.01)

    killer = threading.Thread(target=kill_one_running_worker)
    killer.start()
    try:
        outcome = run_sweep(sweep, folder, RayEngine())
    finally:
        stop.set()
        killer.join()
    statuses = [row["status"] for row in outcome.rows]
    assert killed
    assert statuses.count("lost") == 1 and statuses.count("ok") == 5, outcome.rows
    lost = next(row for row in outcome.rows if row["status"] == "lost")
    assert lost["reason"].startswith("the Ray task failed")
    resumed = run_sweep(sweep, folder, RayEngine(), resume=True)
    assert (resumed.ran, resumed.skipped) == (1, 5)
    assert {row["status"] for row in resumed.rows} == {"ok"}
    whole = run_sweep(sweep, tmp_path / "whole", LocalEngine(2))
    assert without_timing(resumed.rows) == without_timing(whole.rows)
