"""Every shipped behavior file is valid, declares the schema, compiles without warnings, passes
`wbc schema`'s JSON Schema and runs without diverging; the examples cover the file format."""

from __future__ import annotations

import json
import os
from pathlib import Path

import jsonschema
import pytest
from typer.testing import CliRunner

from wbcspec.behavior_file.compiler import compile_behavior
from wbcspec.behavior_file.schema import (
    BEHAVIOR_TYPES,
    FrequencyGains,
    StiffnessDampingGains,
)
from wbcspec.behavior_file.yaml_source import load_yaml_source
from wbcspec.cli import app
from wbcspec.runner import run_behavior

REPOSITORY = Path(__file__).resolve().parent.parent.parent
BEHAVIORS = REPOSITORY / "behaviors"
SCHEMA_FILE = REPOSITORY / "schema" / "behavior.schema.json"
SHIPPED = sorted(BEHAVIORS.glob("**/*.yaml"))
EXAMPLES = sorted((BEHAVIORS / "examples").glob("*.yaml"))
# Long enough for every file's first motions and their torques, short enough for the suite.
RUN_SECONDS = 0.3


def name_of(path: Path) -> str:
    return str(path.relative_to(BEHAVIORS))


def test_there_are_shipped_files() -> None:
    assert {"paper", "examples"} <= {path.parent.name for path in SHIPPED}
    assert len(EXAMPLES) >= 4


@pytest.mark.parametrize("path", SHIPPED, ids=name_of)
def test_declares_the_schema_by_its_relative_path(path: Path) -> None:
    relative = Path(os.path.relpath(SCHEMA_FILE, path.parent)).as_posix()
    first_line = path.read_text(encoding="utf-8").splitlines()[0]
    assert first_line == f"# yaml-language-server: $schema={relative}"


@pytest.fixture(scope="module")
def printed_schema() -> dict:
    result = CliRunner().invoke(app, ["schema"])
    assert result.exit_code == 0
    return json.loads(result.stdout)


@pytest.mark.parametrize("path", SHIPPED, ids=name_of)
def test_wbc_schema_output_validates(path: Path, printed_schema: dict) -> None:
    # Read as YAML 1.2, as editors do.
    jsonschema.validate(load_yaml_source(path).data, printed_schema)


# Files shipped to show what the controller does with what it cannot do, and what `wbc check`
# says of them.
EXPECTED_WARNINGS = {"examples/out_of_reach.yaml": ["target out of reach"]}


@pytest.mark.parametrize("path", SHIPPED, ids=name_of)
def test_compiles_without_warnings_and_runs_without_diverging(path: Path) -> None:
    compiled = compile_behavior(path)
    expected = EXPECTED_WARNINGS.get(name_of(path), [])
    warnings = [str(warning) for warning in compiled.warnings]
    assert len(warnings) == len(expected)
    for warning, text in zip(warnings, expected, strict=True):
        assert text in warning
    assert all(row.shadowed != "fully" for row in compiled.summary)
    result = run_behavior(compiled, duration=RUN_SECONDS)
    metrics = result.metrics
    assert not metrics["diverged"]
    assert metrics["ticks"] == round(RUN_SECONDS / compiled.control_dt)
    assert metrics["saturated_ticks"] == 0
    for behavior in metrics["behaviors"]:
        if behavior["max_error"] is not None:
            assert behavior["max_error"] < 10.0, behavior


def test_wbc_check_accepts_every_shipped_file() -> None:
    result = CliRunner().invoke(app, ["check", *map(str, SHIPPED)])
    assert result.exit_code == 0, result.output
    warned = [line for line in result.output.splitlines() if "warning" in line]
    assert len(warned) == sum(map(len, EXPECTED_WARNINGS.values()))
    for name, texts in EXPECTED_WARNINGS.items():
        for text in texts:
            assert any(name in line and text in line for line in warned), (name, text)


def test_examples_cover_every_behavior_type_target_form_schedule_and_gain_form(helpers) -> None:
    behaviors = helpers.behaviors_and_forms(EXAMPLES)
    types = {behavior.type for behavior, _ in behaviors}
    forms = {form for _, form in behaviors if form is not None}
    gains = {
        type(behavior.gains)
        for behavior, _ in behaviors
        if behavior.gains is not None and "gains" in behavior.model_fields_set
    }
    scheduled = any(b.start > 0.0 and b.stop is not None for b, _ in behaviors)
    posture_subset = any(b.type == "posture" and b.joints != "all" for b, _ in behaviors)
    selected_axes = any(b.type == "position" and b.axes != "xyz" for b, _ in behaviors)
    assert types == set(BEHAVIOR_TYPES)
    assert {"hold", "value", "offset", "sine", "waypoints", "keyframe"} <= forms
    assert gains == {FrequencyGains, StiffnessDampingGains}
    assert scheduled and posture_subset and selected_axes
