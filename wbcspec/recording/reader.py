"""A recording read back: per run and behavior its error over time (what `wbc plot` draws)."""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from wbcspec.errors import WbcError
from wbcspec.recording.paths import part, run_color, run_label

TIMELINE = "sim_time"


@dataclass
class BehaviorErrors:
    """One behavior's error norm over a run.

    Attributes:
        name, type_name, priority: the behavior.
        unit: the unit of ``errors`` (the CLI's: mm, rad, ...).
        times: simulation time of each sample [s].
        errors: the error norm, NaN while the behavior has not started.
    """

    name: str
    type_name: str
    priority: int
    unit: str
    times: np.ndarray
    errors: np.ndarray


@dataclass
class RunErrors:
    """One run (one controller) of a recording: its label, colour and behaviors."""

    controller: str
    label: str
    color: tuple[int, int, int]
    behaviors: list[BehaviorErrors] = field(default_factory=list)
    phases: list[dict] = field(default_factory=list)
    """A sequence's phases: ``name``, ``start_s``, ``end_s`` (as the metrics list them)."""


def _first(batch, name: str):
    values = batch.column(name).to_pylist()[0]
    return values[0] if isinstance(values, list) else values


def read_errors(path: Path) -> tuple[dict[str, str], list[RunErrors]]:
    """The recording's properties and, per run, the behaviors' errors.

    Raises:
        WbcError: the file is not a recording, or holds no behavior.
    """
    from rerun.chunk import RrdReader

    try:
        chunks = list(RrdReader(path).stream().to_chunks())
    except Exception as error:  # rerun reports a foreign or truncated file in its own types
        raise WbcError(f"{path}: not a readable Rerun recording ({error})") from None
    static: dict[str, Any] = {}  # entity path to its pyarrow RecordBatch
    temporal: dict[str, list] = defaultdict(list)
    properties: dict[str, str] = {}
    for chunk in chunks:
        entity = chunk.entity_path
        if entity == "/__properties/wbcspec":
            batch = chunk.to_record_batch()
            properties = {name: _first(batch, name) for name in batch.schema.names[1:]}
        elif chunk.is_static and (
            entity.endswith(("/run", "/run/phases")) or "/behaviors/" in entity
        ):
            static[entity] = chunk.to_record_batch()
        elif not chunk.is_static and entity.endswith("/error"):
            temporal[entity].append(chunk.to_record_batch())
    runs = []
    # In the order the runs were given (the `controllers` property), else as the file has them.
    given = [name.strip() for name in properties.get("controllers", "").split(",")]
    prefixes = sorted(
        (entity.removesuffix("/run") for entity in static if entity.endswith("/run")),
        key=lambda prefix: (
            given.index(prefix.strip("/")) if prefix.strip("/") in given else len(given),
            list(static).index(prefix + "/run"),
        ),
    )
    several = len(prefixes) > 1
    for index, prefix in enumerate(prefixes):
        controller = _first(static[prefix + "/run"], "controller")
        name = prefix.strip("/") or controller
        run = RunErrors(
            controller, run_label(controller), run_color(name if several else controller, index)
        )
        if (phases := static.get(prefix + "/run/phases")) is not None:
            columns = {
                key: phases.column(key).to_pylist()[0] for key in ("name", "start_s", "end_s")
            }
            run.phases = [
                {"name": name, "start_s": start, "end_s": end}
                for name, start, end in zip(*columns.values(), strict=True)
            ]
        metas = []
        for entity, batch in static.items():
            if not entity.startswith(prefix + "/behaviors/") or "name" not in batch.schema.names:
                continue
            meta = {
                key: _first(batch, key) for key in ("name", "type", "unit", "priority", "order")
            }
            metas.append(meta)
        for meta in sorted(metas, key=lambda meta: meta["order"]):
            batches = temporal.get(f"{prefix}/behaviors/{part(meta['name'])}/error", [])
            times = np.array(
                [t.total_seconds() for b in batches for t in b.column(TIMELINE).to_pylist()]
            )
            errors = np.array(
                [row[0] for b in batches for row in b.column("Scalars:scalars").to_pylist()],
                dtype=float,
            )
            order = np.argsort(times, kind="stable")
            run.behaviors.append(
                BehaviorErrors(
                    meta["name"],
                    meta["type"],
                    int(meta["priority"]),
                    meta["unit"],
                    times[order],
                    errors[order],
                )
            )
        runs.append(run)
    if not any(run.behaviors for run in runs):
        raise WbcError(f"{path}: the recording holds no behavior errors (not a wbc recording?)")
    return properties, runs
