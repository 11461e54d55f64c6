"""From a sweep file to its points, every varied value checked before any run.

A point is the behavior file's mapping with some values replaced. Each replaced value remembers
where the sweep file wrote it, so that a value the behavior schema (or the robot) refuses is
reported at the sweep file's line and column, under the behavior field it was written into.

Designs, for parameters with listed values or a range (their "options"):

- grid: every combination, the last parameter varying fastest; n = n_1 n_2 … points;
- zip: the i-th option of every parameter together; all have the same number of options;
- random: ``samples`` points, each parameter drawn from its options (a range: uniformly between
  its ends, log-uniformly for a log range).

Parameters with a ``random`` distribution are drawn for every point and every repeat. Every draw
comes from a generator seeded by (seed, point, repeat), so a point's values do not depend on which
points ran before it (a resumed sweep draws the same values).

(About 600 lines, kept together: the design, the points and the check of their values all walk
the same resolved parameters and their source locations; the dotted paths they use are in
`wbcspec.sweep.fields`.)
"""

from __future__ import annotations

import copy
import math
import os
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from itertools import product
from pathlib import Path
from typing import Any

import numpy as np

from wbcspec.behavior_file.yaml_source import YamlDocument, YamlPath
from wbcspec.errors import (
    Diagnostic,
    SourceLocation,
    SpecError,
    in_file_order,
    quoted,
    unknown_name_message,
)
from wbcspec.sweep.fields import (
    default_metrics,
    known_metrics,
    metric_value,
    resolve_path,
    set_path,
)
from wbcspec.sweep.schema import Parameter, SweepFile, load_sweep_file

__all__ = [
    "MAX_POINTS_WITHOUT_YES",
    "RESERVED_COLUMNS",
    "Point",
    "Sweep",
    "load_sweep",
    "metric_value",
]

MAX_POINTS_WITHOUT_YES = 1000
"""A sweep of more points is refused without --yes: a typo in a count (1000 for 10) must not
start hours of runs."""

RESERVED_COLUMNS = ("point", "repeat", "status", "reason", "wall_time_s")
"""Columns of every results table; a parameter or metric cannot take these names."""


@dataclass(frozen=True)
class Point:
    """One run of the sweep.

    Attributes:
        index: the row's number in the results (unique over points and repeats).
        design_index: the design point it repeats.
        repeat: 0 … repeats - 1.
        values: column -> value of every parameter.
        assignments: resolved behavior path -> value, derived fields included.
    """

    index: int
    design_index: int
    repeat: int
    values: dict[str, Any]
    assignments: tuple[tuple[YamlPath, Any], ...]


@dataclass
class _Assignment:
    path: YamlPath
    value: Any
    source: YamlPath  # where the sweep file wrote the value
    path_source: YamlPath  # where it wrote the path (unknown fields are reported there)


@dataclass
class _ResolvedParameter:
    index: int
    column: str
    spec: Parameter
    path: YamlPath | None  # resolved into the behavior file; None: an input of derived fields
    options: list[Any] = field(default_factory=list)  # listed values or the range's values

    @property
    def is_random(self) -> bool:
        return self.spec.random is not None

    def option_source(self, option: int) -> YamlPath:
        if self.spec.values is not None:
            return ("parameters", self.index, "values", option)
        return ("parameters", self.index, "range" if self.spec.range is not None else "random")


@dataclass
class Sweep:
    """A checked sweep file and its points.

    Attributes:
        path: the sweep file.
        spec: its validated structure.
        document: its YAML (for locations).
        behavior_path: the behavior file it varies.
        behavior: the behavior file's YAML.
        points: every run, in order.
        columns: the parameter columns, in the file's order.
        metrics: the metric paths kept.
        warnings: problems that do not stop a sweep.
    """

    path: Path
    spec: SweepFile
    document: YamlDocument
    behavior_path: Path
    behavior: YamlDocument
    points: list[Point]
    columns: list[str]
    metrics: list[str]
    warnings: list[Diagnostic] = field(default_factory=list)
    _parameters: list[_ResolvedParameter] = field(default_factory=list, repr=False)

    def point_data(self, point: Point) -> dict[str, Any]:
        """The behavior file's mapping with the point's values written in."""
        data = copy.deepcopy(self.behavior.data)
        for path, value in point.assignments:
            set_path(data, path, value)
        return data


def _location(document: YamlDocument, loc: YamlPath, prefer_key: bool = False) -> SourceLocation:
    return document.location(loc, prefer_key=prefer_key)


class _Problems:
    """Diagnostics of one sweep file, located through its document."""

    def __init__(self, document: YamlDocument) -> None:
        self.document = document
        self.found: list[Diagnostic] = []

    def add(self, loc: YamlPath, message: str, prefer_key: bool = False) -> None:
        self.found.append(
            Diagnostic(
                _location(self.document, loc, prefer_key),
                ".".join(str(part) for part in loc),
                message,
            )
        )

    def raise_if_any(self) -> None:
        if self.found:
            raise SpecError(self.document.file, in_file_order(self.found))


def _range_values(parameter: Parameter) -> list[float]:
    span = parameter.range
    assert span is not None
    if span.scale == "log":
        values = np.geomspace(span.start, span.stop, span.count)
    else:
        values = np.linspace(span.start, span.stop, span.count)
    # Rounded so that a table of 0.1 steps reads 0.3, not 0.30000000000000004.
    return [float(f"{value:.12g}") for value in values]


def _check_parameter(problems: _Problems, index: int, parameter: Parameter) -> None:
    loc: YamlPath = ("parameters", index)
    given = [name for name in ("values", "range", "random") if getattr(parameter, name) is not None]
    if len(given) != 1:
        problems.add(
            loc,
            "give exactly one of 'values', 'range' or 'random'"
            + (f" (found {' and '.join(given)})" if given else ""),
        )
    if parameter.path is None and parameter.name is None:
        problems.add(loc, "give a 'path' into the behavior file, or a 'name' for derived fields")
    if parameter.values is not None and not parameter.values:
        problems.add((*loc, "values"), "the list of values is empty; give at least one value")
    if (span := parameter.range) is not None:
        if span.count < 1:
            problems.add(
                (*loc, "range", "count"),
                f"the range is empty (count {span.count}); give a count of at least 1",
            )
        if span.scale == "log" and (span.start <= 0 or span.stop <= 0):
            problems.add(
                (*loc, "range"),
                f"a log range needs start and stop > 0, got {span.start:g} and {span.stop:g}",
            )
    if (draw := parameter.random) is not None:
        rloc = (*loc, "random")
        if draw.distribution in ("uniform", "loguniform"):
            if draw.low is None or draw.high is None or draw.mean is not None or draw.std:
                problems.add(rloc, f"a {draw.distribution} distribution takes 'low' and 'high'")
            elif not draw.low < draw.high:
                problems.add(rloc, f"'low' must be below 'high', got {draw.low:g}, {draw.high:g}")
            elif draw.distribution == "loguniform" and draw.low <= 0:
                problems.add(rloc, f"a loguniform distribution needs low > 0, got {draw.low:g}")
        elif draw.mean is None or draw.std is None or draw.low is not None or draw.high is not None:
            problems.add(rloc, "a normal distribution takes 'mean' and 'std'")
        elif not draw.std > 0:
            problems.add(rloc, f"'std' must be > 0, got {draw.std:g}")


def _draw(parameter: _ResolvedParameter, generator: np.random.Generator) -> float:
    draw = parameter.spec.random
    assert draw is not None
    # The fields a distribution takes were checked present (`_check_parameter`).
    if draw.distribution == "uniform":
        assert draw.low is not None and draw.high is not None
        value = generator.uniform(draw.low, draw.high)
    elif draw.distribution == "loguniform":
        assert draw.low is not None and draw.high is not None
        value = math.exp(generator.uniform(math.log(draw.low), math.log(draw.high)))
    else:
        assert draw.mean is not None and draw.std is not None
        value = generator.normal(draw.mean, draw.std)
    return float(value)


def _pick(parameter: _ResolvedParameter, generator: np.random.Generator) -> tuple[Any, int]:
    """A random design's draw from a parameter's options: (value, option index or -1)."""
    span = parameter.spec.range
    if span is not None and span.count > 1:
        if span.scale == "log":
            value = math.exp(generator.uniform(math.log(span.start), math.log(span.stop)))
        else:
            value = generator.uniform(span.start, span.stop)
        return float(value), -1
    option = int(generator.integers(len(parameter.options)))
    return parameter.options[option], option


def _design_choices(
    spec: SweepFile, listed: list[_ResolvedParameter]
) -> Iterator[list[tuple[Any, int]]]:
    """Per design point, each listed parameter's (value, option index)."""
    if spec.design == "grid":
        for combination in product(*(range(len(p.options)) for p in listed)):
            yield [(p.options[o], o) for p, o in zip(listed, combination, strict=True)]
    elif spec.design == "zip":
        count = len(listed[0].options) if listed else 1
        for option in range(count):
            yield [(p.options[option], option) for p in listed]
    else:
        for design_index in range(spec.samples or 0):
            generator = np.random.default_rng([spec.seed, design_index])
            yield [_pick(p, generator) for p in listed]


def _design_size(spec: SweepFile, listed: list[_ResolvedParameter]) -> int:
    if spec.design == "grid":
        return math.prod(len(p.options) for p in listed)
    if spec.design == "zip":
        return len(listed[0].options) if listed else 1
    return spec.samples or 0


def _derived_value(derived, values: dict[str, Any]) -> Any:
    if derived.value is not None:
        return values[derived.value]
    polar = derived.polar
    angle = math.radians(float(values[polar.angle_deg]))
    magnitude = float(values[polar.magnitude])
    # Rounded to 1e-12 so that a push at 90° has no 6e-15 N component along x.
    return [
        round(magnitude * math.cos(angle), 12) + 0.0,
        round(magnitude * math.sin(angle), 12) + 0.0,
        float(polar.z),
    ]


def _behavior_path(path: Path, spec: SweepFile) -> Path:
    behavior = Path(spec.sweep).expanduser()
    # Normalized, so that messages say behaviors/x.yaml rather than sweeps/../behaviors/x.yaml.
    return Path(os.path.normpath(behavior if behavior.is_absolute() else path.parent / behavior))


def load_sweep(path: Path | str, allow_large: bool = False, check_values: bool = True) -> Sweep:
    """Reads a sweep file, builds its points and checks every varied value.

    Args:
        path: the sweep file.
        allow_large: accept more than `MAX_POINTS_WITHOUT_YES` points (--yes); otherwise a larger
            sweep is refused (and with this flag it is a warning).
        check_values: validate the varied values through the behavior schema and the compiler.

    Raises:
        SpecError: every problem found, each with its FILE:LINE:COL.
    """
    from wbcspec.behavior_file.compiler import compile_behavior

    path = Path(path)
    spec, document = load_sweep_file(path)
    problems = _Problems(document)
    behavior_path = _behavior_path(path, spec)
    if not behavior_path.is_file():
        problems.add(("sweep",), f"behavior file not found: {behavior_path}")
        problems.raise_if_any()
    # The behavior file on its own first: a sweep of a broken file has nothing to vary.
    base = compile_behavior(behavior_path)
    behavior = base.document
    data = behavior.data

    parameters: list[_ResolvedParameter] = []
    columns: dict[str, YamlPath] = {}
    for index, parameter in enumerate(spec.parameters):
        _check_parameter(problems, index, parameter)
        column = parameter.name or parameter.path or f"parameter_{index}"
        loc: YamlPath = ("parameters", index, "name" if parameter.name else "path")
        if column in columns:
            first = columns[column][1]
            problems.add(loc, f"duplicate column {quoted(column)} (first at parameters.{first})")
        elif column in RESERVED_COLUMNS:
            problems.add(loc, f"{quoted(column)} is a column of every results table; rename it")
        columns[column] = loc
        resolved = None
        if parameter.path is not None:
            resolved, message = resolve_path(data, parameter.path)
            if message:
                problems.add(("parameters", index, "path"), f"unknown path: {message}")
        entry = _ResolvedParameter(index, column, parameter, resolved)
        if parameter.values:
            entry.options = list(parameter.values)
        elif parameter.range is not None and parameter.range.count >= 1:
            entry.options = _range_values(parameter)
        parameters.append(entry)

    by_column = {p.column: p for p in parameters}
    derived_paths: list[YamlPath | None] = []
    for index, derived in enumerate(spec.derived):
        loc = ("derived", index)
        if (derived.value is None) == (derived.polar is None):
            problems.add(loc, "give exactly one of 'value' or 'polar'")
        names = [(("value",), derived.value)] if derived.value is not None else []
        if derived.polar is not None:
            names += [
                (("polar", "angle_deg"), derived.polar.angle_deg),
                (("polar", "magnitude"), derived.polar.magnitude),
            ]
        for sub, name in names:
            if name not in by_column:
                problems.add((*loc, *sub), unknown_name_message("parameter", name, list(columns)))
        resolved, message = resolve_path(data, derived.path)
        if message:
            problems.add((*loc, "path"), f"unknown path: {message}")
        derived_paths.append(resolved)

    # The metrics of the points: a push the sweep adds reports its own.
    varied = copy.deepcopy(data)
    for varied_path in [p.path for p in parameters] + derived_paths:
        if varied_path is not None:
            set_path(varied, varied_path, None)
    known = known_metrics(varied)
    metrics = spec.metrics if spec.metrics is not None else default_metrics(data)
    for index, metric in enumerate(spec.metrics or []):
        if metric not in known:
            problems.add(("metrics", index), unknown_name_message("metric", metric, known))
        elif metric in columns or metric in RESERVED_COLUMNS:
            problems.add(("metrics", index), f"{quoted(metric)} is also a column's name")

    listed = [p for p in parameters if not p.is_random]
    if spec.design == "zip" and listed:
        counts = {len(p.options) for p in listed}
        if len(counts) > 1:
            problems.add(
                ("design",),
                "a zip design takes the i-th value of every parameter, but they have "
                + ", ".join(f"{p.column}: {len(p.options)}" for p in listed)
                + " values",
            )
    if spec.design == "random" and (spec.samples is None or spec.samples < 1):
        problems.add(
            ("samples",) if spec.samples is not None else ("design",),
            "a random design needs 'samples', the number of points (at least 1)",
        )
    if spec.design != "random" and spec.samples is not None:
        problems.add(
            ("samples",),
            "'samples' is the size of a random design; remove it or set 'design: random'",
        )
    problems.raise_if_any()

    total = _design_size(spec, listed) * spec.repeats
    warnings: list[Diagnostic] = []
    if total > MAX_POINTS_WITHOUT_YES:
        loc = ("design",) if document.has(("design",)) else ("parameters",)
        message = (
            f"the sweep has {total} points, more than {MAX_POINTS_WITHOUT_YES}: "
            "`wbc sweep` runs it only with --yes"
        )
        if not allow_large:
            problems.add(loc, message, prefer_key=True)
            problems.raise_if_any()
        warnings.append(
            Diagnostic(_location(document, loc, True), loc[0], message, severity="warning")
        )

    points, sources = _build_points(spec, parameters, derived_paths)
    sweep = Sweep(
        path=path,
        spec=spec,
        document=document,
        behavior_path=behavior_path,
        behavior=behavior,
        points=points,
        columns=list(columns),
        metrics=list(metrics),
        warnings=warnings + list(base.warnings),
        _parameters=parameters,
    )
    if check_values:
        _check_values(sweep, parameters, derived_paths, sources)
    return sweep


def _assignments(
    spec: SweepFile,
    parameters: list[_ResolvedParameter],
    derived_paths: Sequence[YamlPath | None],
    values: dict[str, Any],
    sources: dict[str, YamlPath],
) -> list[_Assignment]:
    assigned = [
        _Assignment(p.path, values[p.column], sources[p.column], ("parameters", p.index, "path"))
        for p in parameters
        if p.path is not None
    ]
    for index, (derived, path) in enumerate(zip(spec.derived, derived_paths, strict=True)):
        if path is not None:
            assigned.append(
                _Assignment(
                    path,
                    _derived_value(derived, values),
                    ("derived", index),
                    ("derived", index, "path"),
                )
            )
    return assigned


def _build_points(
    spec: SweepFile,
    parameters: list[_ResolvedParameter],
    derived_paths: Sequence[YamlPath | None],
) -> tuple[list[Point], list[dict[str, YamlPath]]]:
    listed = [p for p in parameters if not p.is_random]
    points: list[Point] = []
    all_sources: list[dict[str, YamlPath]] = []
    for design_index, choices in enumerate(_design_choices(spec, listed)):
        chosen = {p.column: choice for p, choice in zip(listed, choices, strict=True)}
        for repeat in range(spec.repeats):
            generator = np.random.default_rng([spec.seed, design_index, repeat, 1])
            values: dict[str, Any] = {}
            sources: dict[str, YamlPath] = {}
            for parameter in parameters:
                if parameter.is_random:
                    values[parameter.column] = _draw(parameter, generator)
                    sources[parameter.column] = parameter.option_source(0)
                else:
                    value, option = chosen[parameter.column]
                    values[parameter.column] = value
                    sources[parameter.column] = parameter.option_source(max(option, 0))
            assigned = _assignments(spec, parameters, derived_paths, values, sources)
            points.append(
                Point(
                    index=len(points),
                    design_index=design_index,
                    repeat=repeat,
                    values=values,
                    assignments=tuple((a.path, a.value) for a in assigned),
                )
            )
            all_sources.append(sources)
    return points, all_sources


def _point_document(sweep: Sweep, assigned: list[_Assignment]) -> YamlDocument:
    """The behavior document with values replaced, each located where the sweep file set it."""
    base = sweep.behavior
    data = copy.deepcopy(base.data)
    values = dict(base._value_locations)
    keys = dict(base._key_locations)
    for assignment in assigned:
        set_path(data, assignment.path, assignment.value)
        here = sweep.document.location(assignment.source)
        written_path = sweep.document.location(assignment.path_source)
        for table in (values, keys):
            for loc in [loc for loc in table if loc[: len(assignment.path)] == assignment.path]:
                del table[loc]
        for depth in range(1, len(assignment.path) + 1):
            prefix = assignment.path[:depth]
            if prefix not in values:
                # A mapping or entry the sweep adds: located at the path that adds it.
                values[prefix] = keys[prefix] = written_path
        values[assignment.path] = here
        keys[assignment.path] = written_path
    return YamlDocument(path=base.path, data=data, _value_locations=values, _key_locations=keys)


def _user_field(field_path: str, assigned: list[_Assignment], written: dict[YamlPath, str]) -> str:
    """A behavior field path with the resolved prefix back in the sweep file's words."""
    for assignment in assigned:
        resolved = ".".join(str(part) for part in assignment.path)
        if field_path == resolved or field_path.startswith(resolved + "."):
            return written[assignment.path] + field_path[len(resolved) :]
    return field_path


def _check_values(
    sweep: Sweep,
    parameters: list[_ResolvedParameter],
    derived_paths: Sequence[YamlPath | None],
    point_sources: list[dict[str, YamlPath]],
) -> None:
    """Compiles, without running, the points that try each parameter's values in turn.

    Starting from the first point, one parameter at a time takes each of its listed values (a
    range: its two ends; a random parameter: the smallest and largest value drawn), so every value
    the sweep writes is validated by the behavior schema and against the robot once, without
    compiling every combination (each of these is a point of a grid). A zip design's rows are
    tried as they are: its values are meant together.
    """
    from wbcspec.behavior_file.compiler import compile_behavior

    spec = sweep.spec
    if not sweep.points:
        return
    first = sweep.points[0]
    written: dict[YamlPath, str] = {}
    for parameter in parameters:
        if parameter.path is not None and parameter.spec.path is not None:
            written[parameter.path] = parameter.spec.path
    for derived, path in zip(spec.derived, derived_paths, strict=True):
        if path is not None:
            written[path] = derived.path
    probes: list[tuple[dict[str, Any], dict[str, YamlPath]]] = [
        (dict(first.values), dict(point_sources[0]))
    ]
    if spec.design == "zip":
        # A zip's values go together: its rows are the combinations to try, not one at a time.
        probes += [
            (dict(point.values), dict(point_sources[point.index]))
            for point in sweep.points
            if point.repeat == 0
        ]
    for parameter in parameters if spec.design != "zip" else [p for p in parameters if p.is_random]:
        if parameter.is_random:
            drawn = [point.values[parameter.column] for point in sweep.points]
            trials = [
                (min(drawn), parameter.option_source(0)),
                (max(drawn), parameter.option_source(0)),
            ]
        elif parameter.spec.range is not None:
            trials = [
                (parameter.options[0], parameter.option_source(0)),
                (parameter.options[-1], parameter.option_source(0)),
            ]
        else:
            trials = [
                (value, parameter.option_source(option))
                for option, value in enumerate(parameter.options)
            ]
        for value, source in trials:
            values = dict(first.values) | {parameter.column: value}
            sources = dict(point_sources[0]) | {parameter.column: source}
            probes.append((values, sources))

    seen: set[str] = set()
    found: list[Diagnostic] = []
    for values, sources in probes:
        assigned = _assignments(spec, parameters, derived_paths, values, sources)
        key = repr([(a.path, a.value) for a in assigned])
        if key in seen:
            continue
        seen.add(key)
        document = _point_document(sweep, assigned)
        try:
            compile_behavior(sweep.behavior_path, document)
        except SpecError as error:
            for diagnostic in error.errors:
                found.append(
                    Diagnostic(
                        diagnostic.location,
                        _user_field(diagnostic.field, assigned, written),
                        diagnostic.message,
                    )
                )
    unique = list(dict.fromkeys((d.location, d.field, d.message) for d in found))
    if unique:
        diagnostics = [Diagnostic(location, name, message) for location, name, message in unique]
        raise SpecError(sweep.document.file, in_file_order(diagnostics))
