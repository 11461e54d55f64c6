"""`Recording`: one Rerun stream to a ``.rrd`` file and/or a live viewer, holding one or more
runs of a behavior file, its properties and its default blueprint.

Wall-clock time is kept out of the file, so the same run gives the same data. `Recording.close`
is safe to call from a ``finally:`` block (also after Ctrl-C) and leaves a file that passes
``rerun rrd verify``.
"""

from __future__ import annotations

import atexit
import importlib.metadata
import uuid
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from wbcspec.recording.blueprint import default_blueprint
from wbcspec.recording.meta import TaskMeta
from wbcspec.recording.paths import run_color, run_label
from wbcspec.recording.recorder import FLUSH_EVERY, LIVE_FLUSH_EVERY, RunRecorder
from wbcspec.recording.scene import VIEW_ASPECT
from wbcspec.robot import Robot

DEFAULT_VIEWER_PORT = 9876
FLUSH_TIMEOUT = 60.0
"""Longest wait [s] for the sinks at `Recording.close` (a live viewer may be gone)."""


def package_versions() -> dict[str, str]:
    """Versions of the packages a run depends on, as recording properties."""
    versions = {}
    for package in ("wbcspec", "mujoco", "pin", "rerun-sdk", "numpy"):
        try:
            versions[f"version.{package}"] = importlib.metadata.version(package)
        except importlib.metadata.PackageNotFoundError:
            continue
    return versions


class Recording:
    """One .rrd file (and/or a live viewer) holding one or more runs of a behavior.

    The default blueprint is sent with the first run (it frames that run's robot and lays out
    its behaviors, levels and joints for every run of ``blueprint_runs``), or at `close` when no
    run was recorded.

    Args:
        path: the .rrd file to write, or None for a live viewer only.
        application_id: Rerun application id (the viewer groups recordings by it).
        live: also stream to a viewer: spawns one, or connects to the one already listening on
            ``viewer_port``.
        properties: recording properties (behavior file text, its sha256, controller names, ...);
            package versions are added unless given. Sent as the recording property
            ``wbcspec`` and as a static markdown ``TextDocument`` at ``/properties``.
        blueprint_runs: prefixes of the runs the default blueprint shows ("" for a single run);
            with several, each run gets its colour and label (`paths.run_color`, `run_label`).
        recording_id: Rerun recording id; a random UUID when None.
        recording_name: name shown in the viewer; the application id when None.
        viewer_port: port of the live viewer.
    """

    def __init__(
        self,
        path: Path | str | None,
        *,
        application_id: str = "wbcspec",
        live: bool = False,
        properties: Mapping[str, str] | None = None,
        blueprint_runs: Sequence[str] = ("",),
        recording_id: str | None = None,
        recording_name: str | None = None,
        viewer_port: int = DEFAULT_VIEWER_PORT,
    ) -> None:
        if path is None and not live:
            raise ValueError("a Recording needs a path, live=True, or both")
        self.path = None if path is None else Path(path)
        self.recording_id = recording_id or str(uuid.uuid4())
        self.runs: list[RunRecorder] = []
        self.blueprint_runs = list(blueprint_runs) or [""]
        self._live = live
        self._blueprint_sent = False
        self.blueprint: rrb.Blueprint | None = None
        """The default blueprint, once sent."""
        self._closed = False
        # send_properties=False: the automatic properties carry the wall-clock start time.
        self.stream = rr.RecordingStream(
            application_id, recording_id=self.recording_id, send_properties=False
        )
        self.stream.set_log_time_enabled(False)
        self.stream.set_log_tick_enabled(False)
        if self.path is not None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
        if live:
            self._connect_live(viewer_port)
        else:
            assert self.path is not None, "a recording that is not live has a file"
            self.stream.save(self.path)
        atexit.register(self.close)
        self.stream.send_recording_name(recording_name or application_id)
        self.properties = {**package_versions(), **dict(properties or {})}
        self._send_properties(self.properties)

    def _connect_live(self, port: int) -> None:
        sinks: list[rr.FileSink | rr.GrpcSink] = (
            [] if self.path is None else [rr.FileSink(str(self.path))]
        )
        try:
            # Spawning is skipped when a viewer already listens on the port.
            rr.spawn(port=port, connect=False, recording=self.stream)
            sinks.append(rr.GrpcSink(f"rerun+http://127.0.0.1:{port}/proxy"))
        except Exception as error:  # no viewer executable, no display, ...
            if self.path is None:
                raise
            message = f"no live Rerun viewer ({error}); recording to the file only"
            warnings.warn(message, stacklevel=3)
        self.stream.set_sinks(*sinks)

    def _send_blueprint(self, recorder: RunRecorder | None) -> None:
        if self._blueprint_sent:
            return
        self._blueprint_sent = True
        layout = None if recorder is None else recorder.layout
        blueprint = default_blueprint(self.blueprint_runs, layout)
        self.blueprint = blueprint
        # A live viewer switches to it; a file keeps it as the layout it opens with.
        self.stream.send_blueprint(blueprint, make_active=self._live, make_default=True)

    def _send_properties(self, properties: Mapping[str, str]) -> None:
        if not properties:
            return
        try:
            values: dict[str, Any] = dict(properties)  # any names, none of AnyValues' options
            self.stream.send_property("wbcspec", rr.AnyValues(**values))
        except Exception as error:  # the TextDocument below carries them too
            warnings.warn(f"cannot send recording properties: {error}", stacklevel=3)
        lines = []
        for key, value in properties.items():
            if "\n" in value:
                lines += [f"## {key}", "", "```", value.rstrip("\n"), "```", ""]
            else:
                lines.append(f"- **{key}**: `{value}`")
        self.stream.log(
            "/properties",
            rr.TextDocument("\n".join(lines), media_type=rr.MediaType.MARKDOWN),
            static=True,
        )

    def run(
        self,
        prefix: str,
        robot: Robot,
        evaluations_meta: Sequence[TaskMeta],
        levels_meta: Sequence[int],
        *,
        flush_every: int | None = None,
        pushes: Sequence[tuple[str, np.ndarray]] = (),
        controller: str | None = None,
    ) -> RunRecorder:
        """Start recording one run under ``/<prefix>/`` (everything at the root for "").

        Logs the robot's and the world's geometry (static) at once; ``pushes`` are the (body,
        point) of the pushes the run applies (see `RunRecorder`); ``controller`` names the run's
        controller (the prefix when None). ``flush_every`` defaults to `FLUSH_EVERY` ticks, or
        `LIVE_FLUSH_EVERY` with a live viewer.
        """
        if self._closed:
            raise RuntimeError("the recording is closed")
        if any(run.prefix.strip("/") == prefix.strip("/") for run in self.runs):
            raise ValueError(f"a run with prefix '{prefix}' is already recorded")
        several = len(self.blueprint_runs) > 1
        index = (
            self.blueprint_runs.index(prefix) if prefix in self.blueprint_runs else len(self.runs)
        )
        recorder = RunRecorder(
            self.stream,
            prefix,
            robot,
            evaluations_meta,
            levels_meta,
            flush_every=flush_every or (LIVE_FLUSH_EVERY if self._live else FLUSH_EVERY),
            color=run_color(prefix, index) if several else None,
            label=run_label(prefix) if several else "",
            pushes=pushes,
            controller=controller or prefix,
            # A comparison's views share the width of one.
            view_aspect=VIEW_ASPECT / max(1, len(self.blueprint_runs)),
        )
        self.runs.append(recorder)
        self._send_blueprint(recorder)
        return recorder

    def close(self) -> None:
        """Send every buffered step, then flush and close the file and viewer connections.

        Idempotent; safe in a ``finally:`` block.
        """
        if self._closed:
            return
        self._closed = True
        atexit.unregister(self.close)
        try:
            for recorder in self.runs:
                recorder.finish()
            self._send_blueprint(None)
        finally:
            try:
                self.stream.flush(timeout_sec=FLUSH_TIMEOUT)
            except Exception as error:  # a live viewer that went away must not lose the file
                warnings.warn(f"Rerun flush did not complete: {error}", stacklevel=2)
            finally:
                # Closes the file with its footer (and the viewer connection).
                self.stream.disconnect()

    def __enter__(self) -> Recording:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()
