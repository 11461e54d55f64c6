"""Running a sweep's points: on local worker processes, or as tasks on a Ray cluster.

Each point is a `PointTask` (the behavior mapping to compile and what to keep) that `run_point`
turns into a row; a point that fails (a value the compiler refuses, a diverged run, an exception)
is a row with status ``failed`` and its reason. A point whose worker dies (killed, out of memory,
a lost node) is a row with status ``lost``: `--resume` runs it again.

Both engines stream each row back to the caller as the point finishes and keep at most one point
per worker (local) or per CPU of the cluster (Ray) running: a Ctrl-C loses only the running ones.
"""

from __future__ import annotations

import logging
import math
import multiprocessing
import os
import signal
import time
from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from multiprocessing.connection import Connection, wait
from pathlib import Path
from typing import Any

__all__ = ["LocalEngine", "PointTask", "RayEngine", "lost_row", "run_point"]

Row = dict[str, Any]
ResultCallback = Callable[[Row], None]
StartCallback = Callable[["PointTask", int], None]


@dataclass(frozen=True)
class PointTask:
    """What a worker needs to run one point, all plain data (pickled to the worker).

    Attributes:
        index: the point's row number.
        repeat: its repeat.
        values: its parameter columns.
        behavior_path: the behavior file (a robot's MJCF path is relative to its folder).
        data: the behavior mapping with the point's values written in.
        metrics: metric paths to keep.
        recording: where to record the run (None: not recorded).
    """

    index: int
    repeat: int
    values: dict[str, Any]
    behavior_path: str
    data: dict[str, Any]
    metrics: tuple[str, ...]
    recording: str | None = None


def _row(task: PointTask, status: str, reason: str, metrics: dict | None, wall: float) -> Row:
    from wbcspec.sweep.design import metric_value

    row: Row = {"point": task.index, "repeat": task.repeat, **task.values}
    row["status"] = status
    row["reason"] = reason
    for name in task.metrics:
        value = None if metrics is None else metric_value(metrics, name)
        row[name] = value
    row["wall_time_s"] = wall
    return row


def lost_row(task: PointTask, reason: str) -> Row:
    """The row of a point whose worker died before it finished."""
    return _row(task, "lost", reason, None, math.nan)


def run_point(task: PointTask) -> Row:
    """Compiles and runs one point; never raises for a problem of the point itself.

    Returns:
        The row: the point's values, ``status`` (``ok`` or ``failed``), ``reason`` (empty when
        ok), the kept metrics (None where the run did not get that far) and ``wall_time_s``.
    """
    from wbcspec.behavior_file.compiler import compile_behavior
    from wbcspec.behavior_file.yaml_source import YamlDocument
    from wbcspec.errors import SpecError, WbcError
    from wbcspec.runner import run_behavior

    started = time.perf_counter()
    try:
        document = YamlDocument(path=Path(task.behavior_path), data=task.data)
        compiled = compile_behavior(task.behavior_path, document)
    except SpecError as error:
        reason = "; ".join(
            f"{d.field}: {d.message}" if d.field else d.message for d in error.errors
        )
        return _row(task, "failed", reason, None, time.perf_counter() - started)
    except WbcError as error:
        return _row(task, "failed", str(error), None, time.perf_counter() - started)
    try:
        if task.recording is not None:
            result = _run_recorded(compiled, Path(task.recording))
        else:
            result = run_behavior(compiled)
    except Exception as error:  # a numerical failure of one point must not end the sweep
        reason = f"{type(error).__name__}: {error}"
        return _row(task, "failed", reason, None, time.perf_counter() - started)
    metrics = result.metrics
    status, reason = "ok", ""
    if metrics["diverged"]:
        status = "failed"
        reason = f"diverged at {metrics['duration_s']:.3f} s"
    return _row(task, status, reason, metrics, time.perf_counter() - started)


def _run_recorded(compiled, path: Path):
    from wbcspec.recording import Recording, controller_metadata
    from wbcspec.runner import run_behavior

    path.parent.mkdir(parents=True, exist_ok=True)
    controller = compiled.build_controller()
    recording = Recording(
        path,
        live=False,
        properties={"behavior_file": str(compiled.path), "behavior_text": compiled.text},
        blueprint_runs=[""],
    )
    try:
        tasks, levels = controller_metadata(controller)
        recorder = recording.run("", compiled.robot, tasks, levels)

        def observer(now: float, simulator, output) -> None:
            recorder.log_step(now, simulator.data, output)

        result = run_behavior(compiled, controller, observer=observer)
        recorder.flush()
    finally:
        recording.close()
    return result


# --- local worker processes ----------------------------------------------------------------


def _worker_main(connection: Connection) -> None:
    """A worker process: runs the points it is sent, one at a time, until it is sent None."""
    # Ctrl-C is the parent's: it keeps the finished rows and stops the workers itself.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    while True:
        task = connection.recv()
        if task is None:
            return
        connection.send(run_point(task))


@dataclass
class _Worker:
    process: Any
    connection: Connection
    task: PointTask | None = None


class LocalEngine:
    """Points on worker processes of this machine, one point per worker at a time.

    Workers are started fresh (``spawn``), so a worker holds no state of the parent's; a worker
    that dies is replaced and only its running point is lost.
    """

    def __init__(self, workers: int | None = None) -> None:
        self.workers = workers or os.cpu_count() or 1
        self.description = f"{self.workers} local worker{'s' if self.workers > 1 else ''}"

    def run(
        self,
        tasks: Iterable[PointTask],
        on_result: ResultCallback,
        on_start: StartCallback | None = None,
    ) -> None:
        """Runs every task, calling ``on_result`` with each row as it finishes.

        Raises:
            KeyboardInterrupt: after stopping the workers (the rows already delivered are kept).
        """
        context = multiprocessing.get_context("spawn")
        pending = deque(tasks)
        workers: list[_Worker] = []

        def start() -> _Worker:
            parent, child = context.Pipe()
            process = context.Process(target=_worker_main, args=(child,), daemon=True)
            process.start()
            child.close()
            worker = _Worker(process, parent)
            workers.append(worker)
            return worker

        def assign(worker: _Worker) -> None:
            if pending:
                worker.task = pending.popleft()
                worker.connection.send(worker.task)
                if on_start is not None:
                    on_start(worker.task, worker.process.pid)
            else:
                worker.task = None
                worker.connection.send(None)

        try:
            for _ in range(min(self.workers, len(pending))):
                assign(start())
            while any(worker.task is not None for worker in workers):
                busy = [worker for worker in workers if worker.task is not None]
                waitables = [w.connection for w in busy] + [w.process.sentinel for w in busy]
                ready = set(wait(waitables))
                for worker in busy:
                    if worker.connection in ready and worker.connection.poll():
                        try:
                            row = worker.connection.recv()
                        except (EOFError, OSError):
                            row = None
                        if row is not None:
                            on_result(row)
                            assign(worker)
                            continue
                    if worker.process.sentinel in ready or not worker.process.is_alive():
                        worker.process.join()
                        assert worker.task is not None  # a busy worker's
                        on_result(lost_row(worker.task, _death(worker.process.exitcode)))
                        worker.task = None
                        workers.remove(worker)
                        if pending:
                            assign(start())
        finally:
            for worker in workers:
                if worker.process.is_alive() and worker.task is not None:
                    worker.process.kill()
                worker.process.join(timeout=5)
                if worker.process.is_alive():
                    worker.process.kill()
                    worker.process.join()


def _death(exitcode: int | None) -> str:
    if exitcode is not None and exitcode < 0:
        try:
            name = signal.Signals(-exitcode).name
        except ValueError:
            name = f"signal {-exitcode}"
        return f"the worker process died ({name}) while running this point"
    return f"the worker process exited (code {exitcode}) while running this point"


# --- Ray ----------------------------------------------------------------------------------


class RayEngine:
    """Points as Ray tasks of one CPU each, on a running cluster (or the Ray session already
    started in this process).

    Tasks are submitted a window at a time (twice the cluster's CPUs) and collected as they
    finish, so results stream back and a Ctrl-C cancels only what is submitted. A task is not
    retried when its worker dies (Ray's default would run it again unseen); the point is a ``lost``
    row instead, which ``--resume`` runs again.
    """

    def __init__(self, address: str | None = None) -> None:
        self.address = address
        self.workers: int | None = None  # the cluster's CPUs, once connected
        self.description = f"Ray at {address}" if address else "Ray"

    def run(
        self,
        tasks: Iterable[PointTask],
        on_result: ResultCallback,
        on_start: StartCallback | None = None,
    ) -> None:
        import ray

        started_here = False
        if not ray.is_initialized():
            # "local": a Ray instance of this machine, started here and stopped at the end.
            address = None if self.address == "local" else self.address
            ray.init(address=address, logging_level=logging.ERROR, log_to_driver=False)
            started_here = True
        try:
            self._run(ray, tasks, on_result)
        finally:
            if started_here:
                ray.shutdown()

    def _run(self, ray, tasks: Iterable[PointTask], on_result: ResultCallback) -> None:
        remote = ray.remote(num_cpus=1, max_retries=0)(run_point)
        cpus = int(ray.cluster_resources().get("CPU", 1))
        self.workers = cpus
        window = max(2 * cpus, 2)
        pending = deque(tasks)
        running: dict[Any, PointTask] = {}
        try:
            while pending or running:
                while pending and len(running) < window:
                    task = pending.popleft()
                    running[remote.remote(task)] = task
                finished, _ = ray.wait(list(running), num_returns=1)
                for reference in finished:
                    task = running.pop(reference)
                    try:
                        row = ray.get(reference)
                    except Exception as error:  # worker or node died: the point is lost
                        row = lost_row(task, f"the Ray task failed: {type(error).__name__}")
                    on_result(row)
        finally:
            for reference in running:
                ray.cancel(reference, force=True)
