"""Every field of the schema, given a value of every YAML kind: a clean error or acceptance.

Three complete files (a fixed base with every behavior type and target form, a standing robot
with its pushes and contacts, a sequence with every kind of exit) hold every field of every
model of the schema. Each field, in turn, gets null, a boolean, an integer, a float, a huge
float, a string, a list and a mapping; the file is compiled as `wbc check` would. Whatever the
value, the result is a compiled file or a `SpecError` whose every line is located in the file,
never another exception.
"""

from __future__ import annotations

import copy
import json
from pathlib import Path

import pytest

from wbcspec.behavior_file.compiler import compile_behavior
from wbcspec.behavior_file.schema import behavior_json_schema
from wbcspec.errors import SpecError

HAND_VALUE = {"value": [0.3, 0.3, 1.0]}
OBSTACLES = [
    {
        "name": "ball",
        "shape": "sphere",
        "position": [0.4, 0.3, 1.0],
        "size": [0.05],
        "orientation": [1, 0, 0, 0],
        "rgba": [1, 0, 0, 1],
    }
]
FIXED = {
    "name": "every_field",
    "description": "every field of a fixed-base file",
    "robot": "humanoid",
    "base": "fixed",
    "duration": 0.5,
    "rate": 500,
    "timestep": 0.001,
    "controller": "dynamically_consistent",
    "initial": {"keyframe": "stand", "joints": {"left_elbow": -0.5}},
    "obstacles": OBSTACLES,
    "limits": {"joint_margin": 0.005, "max_joint_speed": 8.0},
    "behaviors": [
        {
            "name": "hand",
            "type": "position",
            "frame": "left_hand",
            "point": [0, 0, 0],
            "axes": "xyz",
            "max_speed": 1.0,
            "priority": 0,
            "weight": 1.0,
            "gains": {"frequency": 2.0, "damping_ratio": 1.0},
            "start": 0.0,
            "stop": 0.4,
            "blend": 0.1,
            "target": HAND_VALUE,
        },
        {
            "name": "hand_sine",
            "type": "position",
            "frame": "right_hand",
            "priority": 1,
            "gains": {"stiffness": 10.0, "damping": 6.0},
            "target": {
                "sine": {"amplitude": [0.01, 0, 0], "frequency": 1.0, "phase": 0.0},
                "offset": [0, 0, 0],
            },
        },
        {
            "name": "hand_path",
            "type": "pose",
            "frame": "right_hand",
            "point": [0, 0, 0],
            "max_speed": 1.0,
            "max_angular_speed": 3.0,
            "priority": 2,
            "target": {
                "waypoints": [{"time": 0.2, "value": [0, 0, 0.01, 0, 0, 0]}],
                "relative": True,
            },
        },
        {"name": "head", "type": "orientation", "frame": "head", "priority": 2, "max_speed": 3.0},
        {
            "name": "head_value",
            "type": "orientation",
            "frame": "head",
            "priority": 3,
            "target": {"value": [1, 0, 0, 0]},
        },
        {
            "name": "com",
            "type": "com",
            "axes": "xy",
            "max_speed": 0.3,
            "priority": 2,
            "target": {"offset": [0, 0]},
        },
        {
            "name": "elbow",
            "type": "posture",
            "joints": ["left_elbow"],
            "max_speed": 3.0,
            "priority": 3,
            "target": {"value": {"left_elbow": -0.5}},
        },
        {
            "name": "keyframe",
            "type": "posture",
            "joints": "all",
            "priority": 4,
            "target": {"keyframe": "stand"},
        },
        {
            "name": "waist",
            "type": "posture",
            "joints": ["waist_yaw"],
            "priority": 3,
            "target": {
                "sine": {"amplitude": [0.1], "frequency": [0.5], "phase": [0.0]},
                "offset": [0.0],
            },
        },
        {
            "name": "roll",
            "type": "posture",
            "joints": ["waist_roll"],
            "priority": 3,
            "target": {"waypoints": [{"time": 0.2, "value": [0.05]}], "relative": False},
        },
        {
            "name": "shift",
            "type": "posture",
            "joints": ["waist_pitch"],
            "priority": 3,
            "target": {"offset": [0.05]},
        },
        {"name": "limits", "type": "joint_limits", "joints": "all", "margin": 0.1, "priority": 0},
        {
            "name": "avoid",
            "type": "obstacle",
            "bodies": ["left_hand_link"],
            "obstacles": ["ball"],
            "threshold": 0.05,
            "priority": 0,
        },
        {
            "name": "look",
            "type": "look_at",
            "frame": "head",
            "axis": [1, 0, 0],
            "at": "left_hand",
            "at_point": [0, 0, 0],
            "max_speed": 3.0,
            "priority": 3,
        },
        {
            "name": "apart",
            "type": "distance",
            "frame": "left_hand",
            "point": [0, 0, 0],
            "to": "right_hand",
            "to_point": [0, 0, 0],
            "max_speed": 1.0,
            "priority": 3,
            "target": {"value": [0.4]},
        },
        {"name": "effort", "type": "effort", "priority": 5},
    ],
}
FLOATING = {
    "name": "every_field_standing",
    "base": "floating",
    "duration": 0.5,
    "initial": {
        "keyframe": "stand",
        "joints": {"left_elbow": -0.5},
        "base_position": [0, 0, 0.946],
        "base_orientation": [1, 0, 0, 0],
    },
    "contacts": [{"frame": "left_foot", "type": "flat", "friction": 1.0}, "right_foot"],
    "pushes": [
        {
            "body": "torso_link",
            "force": [10, 0, 0],
            "start": 0.1,
            "duration": 0.1,
            "point": [0, 0, 0],
        }
    ],
    "behaviors": [{"name": "com", "type": "com", "priority": 0}],
}
SEQUENCE = {
    "name": "every_field_sequence",
    "base": "floating",
    "duration": 2.0,
    "pushes": [{"body": "torso_link", "force": [10, 0, 0], "start": 0.1, "duration": 0.1}],
    "behaviors": [
        {"name": "hand", "type": "position", "frame": "left_hand", "priority": 0},
        {"name": "posture", "type": "posture", "priority": 1},
    ],
    "phases": [
        {
            "name": "reach",
            "description": "a phase with every field",
            "remove": ["posture"],
            "change": [
                {
                    "name": "hand",
                    "priority": 0,
                    "weight": 1.0,
                    "gains": {"frequency": 2.0, "damping_ratio": 1.0},
                    "target": {"offset": [0.05, 0, 0]},
                }
            ],
            "add": [{"name": "head", "type": "orientation", "frame": "head", "priority": 1}],
            "blend": 0.1,
            "until": [
                {"elapsed": 0.5, "then": "wait"},
                {"error_below": {"behavior": "hand", "tolerance": 0.01, "dwell": 0.1}},
                {"speed_below": {"behavior": "hand", "bound": 0.01, "dwell": 0.1}},
                {"contact": {"body": "left_hand_link", "event": "made", "dwell": 0.0}},
                {"push_absorbed": {"margin": 0.0, "dwell": 0.2}},
            ],
            "timeout": {"after": 1.0, "then": "end"},
        },
        {"name": "wait"},
    ],
}
COMMON = {
    "weight": 1.0,
    "gains": {"frequency": 2.0, "damping_ratio": 1.0},
    "start": 0.0,
    "stop": 0.45,
    "blend": 0.1,
}
# A sequence decides when its behaviors act: start, stop and blend are not theirs.
for _base in (FIXED, FLOATING):
    for _behavior in _base["behaviors"]:
        # Every behavior carries every common field (its own gains, when it has some, kept).
        _behavior.update({**copy.deepcopy(COMMON), **_behavior})
# The fixed-base file in parts of four behaviors: a mutant is parsed and compiled whole, so
# short files keep the test fast.
BASES = {
    **{
        f"fixed-{start // 4}": {
            **(FIXED if start == 0 else {"name": "part", "duration": 0.5, "obstacles": OBSTACLES}),
            "behaviors": FIXED["behaviors"][start : start + 4],
        }
        for start in range(0, len(FIXED["behaviors"]), 4)
    },
    "floating": FLOATING,
    "sequence": SEQUENCE,
}

KINDS = {
    "null": None,
    "bool": True,
    "int": 3,
    "float": 0.25,
    "huge": 1e308,
    "string": "text",
    "list": [1, "a"],
    "mapping": {"a": 1},
}


def _yaml(document: dict) -> str:
    """The document as YAML: JSON is YAML 1.2's flow style, and written out in full."""
    return json.dumps(document, indent=1)


def _mappings(value):
    if isinstance(value, dict):
        yield value
        for child in value.values():
            yield from _mappings(child)
    elif isinstance(value, list):
        for child in value:
            yield from _mappings(child)


def _paths(value, prefix=()):
    """Every field below the root, at every depth: mapping entries, every item of a list of
    mappings (each may be another model), the first item of a list of numbers or names."""
    if isinstance(value, dict):
        children = list(value.items())
    elif any(isinstance(item, dict) for item in value):
        children = list(enumerate(value))
    else:
        children = list(enumerate(value))[:1]
    for key, child in children:
        yield (*prefix, key)
        if isinstance(child, dict | list) and child:
            yield from _paths(child, (*prefix, key))


def _replaced(document: dict, path: tuple, value) -> dict:
    mutant = copy.deepcopy(document)
    node = mutant
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    return mutant


def test_the_bases_hold_every_field_of_every_model() -> None:
    schema = behavior_json_schema()
    mappings = [mapping for base in BASES.values() for mapping in _mappings(base)]
    # An exit holds one condition: the exits of the sequence hold every field between them.
    exits = [exit_ for phase in SEQUENCE["phases"] for exit_ in phase.get("until", [])]
    mappings.append({key: None for exit_ in exits for key in exit_})
    missing = [
        name
        for name, model in schema["$defs"].items()
        if model.get("properties")
        and not any(set(model["properties"]) <= set(mapping) for mapping in mappings)
    ]
    assert missing == []
    top_level = {key for base in BASES.values() for key in base}
    assert sum(len(base["behaviors"]) for name, base in BASES.items() if "fixed" in name) == len(
        FIXED["behaviors"]
    )
    assert set(schema["properties"]) <= top_level


@pytest.mark.parametrize("base", list(BASES))
def test_the_bases_compile(tmp_path: Path, base: str) -> None:
    path = tmp_path / "base.yaml"
    path.write_text(_yaml(BASES[base]))
    assert compile_behavior(path).spec.name


@pytest.fixture
def robots_loaded_once(monkeypatch: pytest.MonkeyPatch) -> None:
    """The compiler's robot loading, cached: thousands of mutants name the same few robots.
    A cached model gets its own step back (a file's `timestep` replaces it)."""
    from wbcspec.behavior_file import compiler

    load = compiler.load_robot
    cache: dict = {}

    def cached(robot, base, obstacles=(), relative_to=None):
        key = (robot, base, tuple(obstacles), relative_to)
        if key not in cache:
            loaded = load(robot, base, obstacles, relative_to=relative_to)
            cache[key] = (loaded, float(loaded.mj_model.opt.timestep))
        loaded, timestep = cache[key]
        loaded.mj_model.opt.timestep = timestep
        return loaded

    monkeypatch.setattr(compiler, "load_robot", cached)


@pytest.mark.slow
@pytest.mark.usefixtures("robots_loaded_once")
@pytest.mark.parametrize("base", list(BASES))
def test_every_field_with_every_kind_of_value(tmp_path: Path, base: str) -> None:
    document = BASES[base]
    path = tmp_path / "mutant.yaml"
    outcomes = {"accepted": 0, "refused": 0}
    for field in _paths(document):
        for kind, value in KINDS.items():
            path.write_text(_yaml(_replaced(document, field, value)))
            case = f"{'.'.join(map(str, field))} = {kind}"
            try:
                compile_behavior(path)
            except SpecError as error:
                lines = str(error).splitlines()
                assert lines, case
                # Every problem is one line that names the file, and its place in it.
                assert all(line.startswith(f"{path}:") for line in lines), (case, lines)
                outcomes["refused"] += 1
            except Exception as error:  # nothing else may escape
                pytest.fail(f"{case}: {type(error).__name__}: {error}")
            else:
                outcomes["accepted"] += 1
    # Both outcomes occur: a field's wrong kinds are refused, some right ones accepted.
    assert outcomes["refused"] > outcomes["accepted"] > 0
