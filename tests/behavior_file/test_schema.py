"""Tests of the behavior-file schema: good files load, bad ones get exact, located messages."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import tempfile
from pathlib import Path

import jsonschema
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from wbcspec.behavior_file.schema import (
    BEHAVIOR_TYPES,
    BehaviorFile,
    FrequencyGains,
    JointWaypointsTarget,
    KeyframeTarget,
    PostureBehavior,
    StiffnessDampingGains,
    VectorSineTarget,
    VectorValueTarget,
    VectorWaypointsTarget,
    behavior_json_schema,
    load_behavior_spec,
)
from wbcspec.behavior_file.yaml_source import load_yaml_source
from wbcspec.errors import SpecError, nearest_names, unknown_name_message

HERE = Path(__file__).parent
GOOD = HERE / "good"
BAD = HERE / "bad"
REPOSITORY = HERE.parent.parent
SCHEMA_FILE = REPOSITORY / "schema" / "behavior.schema.json"
SCHEMA_HEADER = "# yaml-language-server: $schema=../../../schema/behavior.schema.json"

GOOD_FILES = sorted(GOOD.glob("*.yaml"))
BAD_FILES = sorted(BAD.glob("*.yaml"))


def refusal(path: Path) -> SpecError:
    """Loads a file that must be refused and returns the error."""
    with pytest.raises(SpecError) as caught:
        load_behavior_spec(path)
    return caught.value


def load_text(tmp_path: Path, text: str) -> BehaviorFile:
    path = tmp_path / "spec.yaml"
    path.write_text(text, encoding="utf-8")
    return load_behavior_spec(path)[0]


# --- good files ---------------------------------------------------------------------------


def test_there_are_good_files() -> None:
    assert len(GOOD_FILES) >= 2


@pytest.mark.parametrize("path", GOOD_FILES, ids=lambda path: path.name)
def test_good_file_loads(path: Path) -> None:
    spec, document = load_behavior_spec(path)
    assert spec.behaviors
    assert document.path == path


@pytest.mark.parametrize("path", GOOD_FILES, ids=lambda path: path.name)
def test_good_file_declares_the_schema(path: Path) -> None:
    assert path.read_text(encoding="utf-8").splitlines()[0] == SCHEMA_HEADER


def test_good_files_cover_every_behavior_type_and_target_form(helpers) -> None:
    behaviors = helpers.behaviors_and_forms(GOOD_FILES)
    types = {behavior.type for behavior, _ in behaviors}
    forms = {form for _, form in behaviors if form == "hold"}
    forms |= {
        f"{behavior.type}:{form}" for behavior, form in behaviors if form not in (None, "hold")
    }
    assert types == set(BEHAVIOR_TYPES)
    vector_forms = {"value", "offset", "sine", "waypoints"}
    for behavior_type in ("position", "orientation", "pose", "com"):
        assert {f"{behavior_type}:{form}" for form in vector_forms} <= forms, behavior_type
    assert {f"posture:{form}" for form in (*vector_forms, "keyframe")} <= forms
    assert "hold" in forms


def test_reach_file_values() -> None:
    spec, _ = load_behavior_spec(GOOD / "reach_and_posture.yaml")
    assert spec.rate == 1000.0  # written `1e3`
    behaviors = {behavior.name: behavior for behavior in spec.behaviors}
    reach = behaviors["left_hand_reach"]
    assert isinstance(reach.target, VectorWaypointsTarget)
    assert [waypoint.time for waypoint in reach.target.waypoints] == [1.0, 2.5]
    assert reach.start == 0.5 and reach.stop == 5.0 and reach.blend == 0.3
    wave = behaviors["right_hand_wave"]
    assert isinstance(wave.target, VectorSineTarget)
    assert wave.target.sine.frequency == [0.5, 1.0]
    assert wave.axes == "yz"
    assert behaviors["com_hold"].target == "hold"
    assert isinstance(behaviors["left_hand_level"].gains, StiffnessDampingGains)
    assert behaviors["effort"].gains is None


def test_defaults() -> None:
    spec, _ = load_behavior_spec(GOOD / "minimal.yaml")
    assert spec.robot == "humanoid"
    assert spec.base == "fixed"
    assert spec.rate is None and spec.timestep is None  # the compiler picks the model's rate
    assert spec.controller == "dynamically_consistent"
    assert spec.obstacles == [] and spec.pushes == [] and spec.contacts is None
    (posture,) = spec.behaviors
    assert isinstance(posture, PostureBehavior)
    assert posture.joints == "all"
    assert posture.target == "hold"
    assert posture.weight == 1.0 and posture.start == 0.0 and posture.stop is None
    assert posture.blend == 0.2
    assert posture.gains == FrequencyGains(frequency=2.0, damping_ratio=1.0)


def test_quaternions_are_normalised() -> None:
    spec, _ = load_behavior_spec(GOOD / "walk_in_clutter.yaml")
    assert spec.initial.base_orientation == [1.0, 0.0, 0.0, 0.0]  # written [2, 0, 0, 0]
    table = spec.obstacles[1]
    assert math.isclose(math.hypot(*table.orientation), 1.0)


def test_target_quaternions_are_normalised(tmp_path: Path) -> None:
    spec = load_text(
        tmp_path,
        "name: q\nduration: 1\nbehaviors:\n"
        "  - {name: a, type: orientation, priority: 0, frame: f,\n"
        "     target: {value: [0, 0, 0, 2]}}\n"
        "  - {name: b, type: pose, priority: 0, frame: f,\n"
        "     target: {value: [1, 2, 3, 0, 3, 0, 0]}}\n",
    )
    orientation, pose = spec.behaviors
    assert isinstance(orientation.target, VectorValueTarget)
    assert orientation.target.value == [0.0, 0.0, 0.0, 1.0]
    assert isinstance(pose.target, VectorValueTarget)
    assert pose.target.value == [1.0, 2.0, 3.0, 0.0, 1.0, 0.0, 0.0]


def test_posture_target_forms(tmp_path: Path) -> None:
    spec, _ = load_behavior_spec(GOOD / "walk_in_clutter.yaml")
    behaviors = {behavior.name: behavior for behavior in spec.behaviors}
    assert isinstance(behaviors["arms_keyframe"].target, KeyframeTarget)
    knees = behaviors["knees_path"].target
    assert isinstance(knees, JointWaypointsTarget)
    assert knees.relative is True
    assert knees.waypoints[1].value == {"left_knee": 0.4, "right_knee": 0.4}


# --- gains --------------------------------------------------------------------------------


def test_frequency_gains_convert_to_stiffness_and_damping() -> None:
    stiffness, damping = FrequencyGains(frequency=2.0, damping_ratio=0.5).stiffness_damping()
    omega = 2 * math.pi * 2.0
    assert math.isclose(stiffness, omega**2)
    assert math.isclose(damping, 2 * 0.5 * omega)


def test_stiffness_damping_gains_are_returned_as_given() -> None:
    assert StiffnessDampingGains(stiffness=100, damping=20).stiffness_damping() == (100, 20)


def test_damping_ratio_defaults_to_critical(tmp_path: Path) -> None:
    spec = load_text(
        tmp_path,
        "name: g\nduration: 1\nbehaviors:\n"
        "  - {name: a, type: posture, priority: 0, gains: {frequency: 1}}\n",
    )
    assert spec.behaviors[0].gains == FrequencyGains(frequency=1.0, damping_ratio=1.0)


# --- python construction ------------------------------------------------------------------


def test_models_can_be_built_in_python() -> None:
    spec = BehaviorFile(
        name="built",
        duration=1.0,
        behaviors=[
            PostureBehavior(
                name="rest",
                type="posture",
                priority=0,
                target=KeyframeTarget(keyframe="stand"),
                gains=StiffnessDampingGains(stiffness=1.0, damping=2.0),
            )
        ],
    )
    assert spec.behaviors[0].gains.stiffness_damping() == (1.0, 2.0)


# --- bad files ----------------------------------------------------------------------------


BAD_CASES: dict[str, list[str]] = {
    "unknown_key.yaml": [
        "8:5: behaviors.0.traget: unknown field 'traget' (did you mean 'target'?)",
    ],
    "unknown_type.yaml": [
        "5:11: behaviors.0.type: unknown behavior type 'postion' (did you mean 'position'? "
        f"valid: {', '.join(BEHAVIOR_TYPES)})",
    ],
    "wrong_type.yaml": [
        "2:11: duration: expected a number, got the string 'two seconds'",
    ],
    "nan_gain.yaml": [
        "8:24: behaviors.0.gains.stiffness: must be a finite number, got .nan",
    ],
    "negative_gain.yaml": [
        "10:22: behaviors.0.gains.damping_ratio: must be >= 0, got -0.5",
    ],
    "negative_weight.yaml": [
        "7:13: behaviors.0.weight: must be >= 0, got -1",
    ],
    "inf_weight.yaml": [
        "7:13: behaviors.0.weight: must be a finite number, got .inf",
    ],
    "bad_axes.yaml": [
        "7:11: behaviors.0.axes: must be a non-empty subset of 'xyz' in that order, without "
        "repeats (x, y, z, xy, xz, yz or xyz); got the string 'yx'",
    ],
    "two_gain_forms.yaml": [
        "8:12: behaviors.0.gains: give either {stiffness, damping} or {frequency, damping_ratio}, "
        "not both",
    ],
    "missing_field.yaml": [
        "4:5: behaviors.0.frame: required field is missing",
    ],
    "duplicate_behavior_name.yaml": [
        "5:12: behaviors.1.name: duplicate behavior name 'hand' (first at index 0)",
    ],
    "yaml11_boolean.yaml": [
        "12:17: behaviors.0.target.relative: expected true or false, got the string 'yes' "
        "(in YAML 1.2, only true and false are booleans)",
    ],
    "unknown_obstacle.yaml": [
        "10:17: behaviors.0.obstacles.0: unknown obstacle 'tabel' (did you mean 'table'?)",
    ],
    "waypoints_not_increasing.yaml": [
        "11:18: behaviors.0.target.waypoints.1.time: waypoint times must strictly increase, but "
        "1 s is not after 1 s",
    ],
    "wrong_target_size.yaml": [
        "9:21: behaviors.0.target.value: expected 2 values (one per axis in 'xz'), got 3",
    ],
    "zero_quaternion.yaml": [
        "5:21: initial.base_orientation: a quaternion [w, x, y, z] must not be zero",
    ],
    "stop_before_start.yaml": [
        "4:64: behaviors.0.stop: must be after start (1.5 s), got 1 s",
    ],
    "bad_target.yaml": [
        "8:13: behaviors.0.target: expected 'hold' or a mapping with one of: value, offset, sine, "
        "waypoints; got the string 'hodl'",
    ],
    "many_problems.yaml": [
        "3:11: duration: must be > 0, got -1",
        "10:13: behaviors.0.weight: must be a finite number, got .nan",
        "11:11: behaviors.1.name: must be a name made of letters, digits, '_' and '-', not "
        "starting with a digit or '-'; got the string '2nd'",
        "14:5: behaviors.1.colour: unknown field 'colour' (valid: name, type, priority, weight, "
        "gains, start, stop, blend, max_speed, axes, target)",
    ],
}


@pytest.mark.parametrize("name", sorted(BAD_CASES))
def test_bad_file_gets_exact_messages(name: str) -> None:
    path = BAD / name
    expected = [f"{path}:{line}" for line in BAD_CASES[name]]
    assert str(refusal(path)).splitlines() == expected


@pytest.mark.parametrize("path", BAD_FILES, ids=lambda path: path.name)
def test_every_bad_file_is_refused_with_located_lines(path: Path) -> None:
    error = refusal(path)
    assert error.diagnostics
    for line in str(error).splitlines():
        assert line.startswith(f"{path}:"), line


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        (
            "behaviors:\n  - {name: a, priority: 0}\n",
            "2:5: behaviors.0.type: required field is missing (one of: "
            f"{', '.join(BEHAVIOR_TYPES)})",
        ),
        (
            "behaviors:\n  - [not, a, mapping]\n",
            "2:5: behaviors.0: expected a behavior (a mapping with 'type', 'name', ...), "
            "got a list",
        ),
        (
            "behaviors:\n  - {name: a, type: pose, priority: 0, frame: f, target: {valu: [1]}}\n",
            "2:59: behaviors.0.target.valu: unknown field 'valu' (did you mean 'value'?)",
        ),
        (
            "behaviors:\n  - {name: a, type: posture, priority: 0, gains: {}}\n",
            "2:50: behaviors.0.gains: expected gains as either {stiffness, damping} or "
            "{frequency, damping_ratio}; got a mapping with keys: none",
        ),
        (
            "behaviors:\n  - {name: a, type: posture, priority: 0, gains: {stiffness: 1}}\n",
            "2:50: behaviors.0.gains.damping: required field is missing",
        ),
        (
            "behaviors:\n  - {name: a, type: posture, priority: 0, gains: {frequency: 500}}\n",
            "2:62: behaviors.0.gains.frequency: must be <= 200, got 500",
        ),
        (
            "behaviors:\n  - {name: a, type: posture, priority: 1.5}\n",
            "2:40: behaviors.0.priority: expected an integer, got the number 1.5",
        ),
        (
            "behaviors:\n  - {name: a, type: posture, priority: 0, joints: alll}\n",
            "2:51: behaviors.0.joints: expected 'all' or a list of joint names; got the string "
            "'alll'",
        ),
        (
            "behaviors:\n  - {name: a, type: posture, priority: 0, joints: [j1, j2], "
            "target: {value: {j3: 1}}}\n",
            "2:82: behaviors.0.target.value.j3: unknown joint 'j3' (valid: j1, j2)",
        ),
        (
            "behaviors:\n  - {name: a, type: com, priority: 0, target: {sine: "
            "{amplitude: [1, 2, 3], frequency: [1, 2]}}}\n",
            "2:88: behaviors.0.target.sine.frequency: expected one frequency per amplitude value "
            "(3), got 2",
        ),
        (
            "base: floting\nbehaviors:\n  - {name: a, type: effort, priority: 0}\n",
            "1:7: base: must be one of 'fixed', 'floating'; got the string 'floting' "
            "(did you mean 'floating'?)",
        ),
        (
            "obstacles:\n  - {name: o, shape: box, position: [0, 0, 0], size: [1]}\n"
            "behaviors:\n  - {name: a, type: effort, priority: 0}\n",
            "2:54: obstacles.0.size: a box needs 3 size values [hx, hy, hz] (half sizes), got 1",
        ),
        (
            "pushes:\n  - {body: torso, force: [1, 2], start: 0, duration: 1}\n"
            "behaviors:\n  - {name: a, type: effort, priority: 0}\n",
            "2:26: pushes.0.force: expected exactly 3 items, got 2",
        ),
        (
            "behaviors: []\n",
            "1:12: behaviors: expected at least 1 item, got 0",
        ),
        (
            "behaviors:\n  - {name: a, type: [position], priority: 0}\n",
            "2:21: behaviors.0.type: expected one of: "
            + ", ".join(BEHAVIOR_TYPES)
            + "; got a list",
        ),
        (
            "behaviors:\n  - {name: a, type: {a: 1}, priority: 0}\n",
            "2:21: behaviors.0.type: expected one of: "
            + ", ".join(BEHAVIOR_TYPES)
            + "; got a mapping",
        ),
        (
            "behaviors:\n  - {name: a, type: look_at, priority: 0, frame: f, axis: [0, 0, 0], "
            "at: g}\n",
            "2:59: behaviors.0.axis: the axis must not be zero",
        ),
        (
            "behaviors:\n  - {name: a, type: look_at, priority: 0, frame: f, at: [1, 0, 1], "
            "at_point: [0, 0, 1]}\n",
            "2:78: behaviors.0.at_point: applies when 'at' names a frame, not when it is a point",
        ),
        (
            "behaviors:\n  - {name: a, type: look_at, priority: 0, frame: f, at: 3}\n",
            "2:57: behaviors.0.at: expected a point [x, y, z] in world [m] or the name of a robot "
            "site or body; got the integer 3",
        ),
        (
            "behaviors:\n  - {name: a, type: distance, priority: 0, frame: f, to: g, "
            "target: {value: [-0.1]}}\n",
            "2:78: behaviors.0.target.value.0: a distance must be positive (it has no direction "
            "at 0), got -0.1",
        ),
        (
            "behaviors:\n  - {name: a, type: distance, priority: 0, frame: f, to: g, "
            "target: {value: [0.1, 0.2]}}\n",
            "2:77: behaviors.0.target.value: expected 1 value (a distance [m]), got 2",
        ),
        (
            "behaviors:\n  - {name: a, type: distance, priority: 0, frame: f, to: f}\n",
            "2:58: behaviors.0.to: the two points are the same: their distance is always 0",
        ),
    ],
)
def test_inline_problems(tmp_path: Path, text: str, expected: str) -> None:
    path = tmp_path / "spec.yaml"
    path.write_text("name: inline\nduration: 1\n" + text, encoding="utf-8")
    line, column, rest = expected.split(":", 2)
    # The two header lines above shift every line number by 2.
    assert str(refusal(path)).splitlines() == [f"{path}:{int(line) + 2}:{column}:{rest}"]


def test_missing_top_level_fields(tmp_path: Path) -> None:
    path = tmp_path / "spec.yaml"
    path.write_text("description: nothing else\n", encoding="utf-8")
    assert str(refusal(path)).splitlines() == [
        f"{path}:1:1: name: required field is missing",
        f"{path}:1:1: duration: required field is missing",
        f"{path}:1:1: behaviors: required field is missing",
    ]


# --- JSON Schema --------------------------------------------------------------------------


def test_schema_has_dialect_and_title() -> None:
    schema = behavior_json_schema()
    assert schema["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    assert schema["title"] == "wbcspec behavior file"
    assert schema["additionalProperties"] is False


def test_committed_schema_is_up_to_date() -> None:
    # Fails when the models change without `python -m wbcspec.behavior_file.schema > schema/...`.
    committed = SCHEMA_FILE.read_text(encoding="utf-8")
    assert json.loads(committed) == behavior_json_schema()
    assert committed == json.dumps(behavior_json_schema(), indent=2) + "\n"


def test_schema_module_prints_the_schema() -> None:
    result = subprocess.run(
        [sys.executable, "-m", "wbcspec.behavior_file.schema"],
        cwd=REPOSITORY,
        capture_output=True,
        text=True,
        check=True,
    )
    assert result.stdout == SCHEMA_FILE.read_text(encoding="utf-8")


def test_every_field_is_described() -> None:
    schema = behavior_json_schema()
    for owner in [schema, *schema["$defs"].values()]:
        for name, field in owner.get("properties", {}).items():
            assert field.get("description"), f"{owner.get('title')}.{name}"


@pytest.mark.parametrize("path", GOOD_FILES, ids=lambda path: path.name)
def test_json_schema_accepts_good_files(path: Path) -> None:
    # Read as YAML 1.2, like editors do (plain PyYAML would read `1e3` as a string).
    data = load_yaml_source(path).data
    jsonschema.validate(data, behavior_json_schema())


# Bad files whose problem the JSON Schema can express (not NaN, cross-references or sizes).
SCHEMA_DETECTABLE = [
    "bad_axes.yaml",
    "bad_target.yaml",
    "missing_field.yaml",
    "negative_gain.yaml",
    "negative_weight.yaml",
    "two_gain_forms.yaml",
    "unknown_key.yaml",
    "unknown_type.yaml",
    "wrong_type.yaml",
    "yaml11_boolean.yaml",
]


@pytest.mark.parametrize("name", SCHEMA_DETECTABLE)
def test_json_schema_rejects_bad_files(name: str) -> None:
    data = load_yaml_source(BAD / name).data
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(data, behavior_json_schema())


# --- name suggestions ---------------------------------------------------------------------


def test_nearest_names() -> None:
    names = ["left_hand", "right_hand", "torso"]
    assert nearest_names("left_hnd", names) == ["left_hand"]
    assert nearest_names("Left_Hand", names)[0] == "left_hand"
    assert nearest_names("zzz", names) == []


def test_unknown_name_message_suggests_or_lists() -> None:
    names = ["left_hand", "right_hand", "torso"]
    assert unknown_name_message("frame", "left_hnd", names) == (
        "unknown frame 'left_hnd' (did you mean 'left_hand'?)"
    )
    assert unknown_name_message("site", "hand", ["hand_l", "hand_r", "foot"]) == (
        "unknown site 'hand' (did you mean 'hand_r' or 'hand_l'?)"
    )
    assert unknown_name_message("frame", "zzz", names) == (
        "unknown frame 'zzz' (valid: left_hand, right_hand, torso)"
    )
    assert unknown_name_message("frame", "zzz", []) == "unknown frame 'zzz' (none are defined)"


def test_unknown_name_message_truncates_long_lists() -> None:
    names = [f"joint{index:02d}" for index in range(30)]
    message = unknown_name_message("joint", "zzz", names)
    assert message == ("unknown joint 'zzz' (valid: " + ", ".join(names[:12]) + ", … (18 more))")


# --- robustness ---------------------------------------------------------------------------


def _load_text_anywhere(text: str) -> None:
    with tempfile.TemporaryDirectory() as directory:
        path = Path(directory) / "fuzz.yaml"
        path.write_text(text, encoding="utf-8", errors="surrogatepass")
        try:
            load_behavior_spec(path)
        except SpecError as error:
            # Whatever the garbage, every problem is one located line.
            assert str(error)
            assert all(line.startswith(str(path)) for line in str(error).splitlines())


YAML_WORDS = (
    "name duration behaviors type priority target gains hold position posture value sine "
    "waypoints 1e3 .nan -.inf ~ true yes 0x1F # é"
)
YAML_PUNCTUATION = [":", ": ", "- ", "\n", "  ", "\t", "[", "]", "{", "}", ",", "'", '"', "? "]
YAML_SPECIALS = ["&a ", "*a", "!!", "!!str ", "<<: ", "---\n", "|\n", ">\n", "%YAML 1.2\n", "\x00"]
YAML_PIECES = st.sampled_from([*YAML_WORDS.split(), *YAML_PUNCTUATION, *YAML_SPECIALS])
SCALARS = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(),
    st.floats(),
    st.text(max_size=10),
    st.sampled_from(["hold", "all", "xyz", "position", "posture", "box", "floating"]),
)
# Every field name of the schema, so random documents often hit real fields.
FIELD_NAMES = st.sampled_from(
    sorted(
        {
            name
            for owner in [behavior_json_schema(), *behavior_json_schema()["$defs"].values()]
            for name in owner.get("properties", {})
        }
    )
)
YAML_VALUES = st.recursive(
    SCALARS,
    lambda children: (
        st.lists(children, max_size=4) | st.dictionaries(FIELD_NAMES, children, max_size=5)
    ),
    max_leaves=20,
)
BEHAVIOR_LIKE = st.fixed_dictionaries(
    {"name": st.sampled_from(["a", "b", "3x"]), "type": st.sampled_from([*BEHAVIOR_TYPES, "x"])},
    optional={
        "priority": SCALARS,
        "target": YAML_VALUES,
        "gains": YAML_VALUES,
        "frame": SCALARS,
        "joints": YAML_VALUES,
        "axes": SCALARS,
        "obstacles": YAML_VALUES,
    },
)
SPEC_LIKE = st.fixed_dictionaries(
    {"name": SCALARS, "duration": SCALARS, "behaviors": st.lists(BEHAVIOR_LIKE, max_size=3)},
    optional={"initial": YAML_VALUES, "obstacles": YAML_VALUES, "pushes": YAML_VALUES},
)

FUZZ = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@FUZZ
@given(st.text(max_size=200))
def test_arbitrary_text_raises_only_spec_errors(text: str) -> None:
    _load_text_anywhere(text)


@FUZZ
@given(st.lists(YAML_PIECES, max_size=40).map("".join))
def test_yaml_like_garbage_raises_only_spec_errors(text: str) -> None:
    _load_text_anywhere(text)


@FUZZ
@given(YAML_VALUES)
def test_random_documents_raise_only_spec_errors(data: object) -> None:
    _load_text_anywhere(yaml.safe_dump(data, allow_unicode=True))


@FUZZ
@given(SPEC_LIKE)
def test_almost_valid_specs_raise_only_spec_errors(data: dict[str, object]) -> None:
    _load_text_anywhere(yaml.safe_dump(data, allow_unicode=True))
