"""The schema of behavior files, as pydantic models, and its user-facing validation.

A behavior file lists prioritized behaviors (tasks) of a whole-body controller: where a frame
should go, how the posture should look, what to avoid. This module defines what such a file may
contain (the models double as the JSON Schema used by editors, see ``schema/behavior.schema.json``):
the file's own settings here, each behavior type's model in its module of `wbcspec.tasks`, found
through the registry (`wbcspec.tasks.registry`). `wbcspec.behavior_file.messages` turns pydantic's
validation errors into one ``file:line:col: field: message`` line per problem.

Regenerate the JSON Schema after changing the models with::

    python -m wbcspec.behavior_file.schema > schema/behavior.schema.json
"""

from __future__ import annotations

import functools
import json
import operator
import typing
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import (
    BaseModel,
    Discriminator,
    Field,
    FiniteFloat,
    Tag,
    ValidationError,
    field_validator,
)

from wbcspec.behavior_file.messages import BEHAVIOR_TYPE_ERROR, diagnostic
from wbcspec.behavior_file.yaml_source import YamlDocument, load_yaml_source
from wbcspec.controller_names import ControllerName
from wbcspec.errors import SpecError, in_file_order, unknown_name_message
from wbcspec.tasks import behavior_types, type_names
from wbcspec.tasks.com import ComBehavior
from wbcspec.tasks.distance import DistanceBehavior
from wbcspec.tasks.effort import EffortBehavior
from wbcspec.tasks.fields import (
    AXES_CHOICES,
    BodyOffset,
    Bounded,
    Force,
    Name,
    NonNegative,
    Positive,
    Problem,
    Quaternion,
    Rgba,
    Vec3,
    _duplicates,
    _Model,
    _raise_problems,
)
from wbcspec.tasks.joint_limits import JointLimitsBehavior
from wbcspec.tasks.look_at import LookAtBehavior
from wbcspec.tasks.obstacle import ObstacleBehavior
from wbcspec.tasks.orientation import OrientationBehavior
from wbcspec.tasks.pose import PoseBehavior
from wbcspec.tasks.position import PositionBehavior
from wbcspec.tasks.posture import PostureBehavior
from wbcspec.tasks.registry import on_change
from wbcspec.tasks.spec import BehaviorBase
from wbcspec.tasks.targets import (
    AnyGains,
    FrequencyGains,
    Gains,
    JointOffsetTarget,
    JointSine,
    JointSineTarget,
    JointValueTarget,
    JointWaypoint,
    JointWaypointsTarget,
    KeyframeTarget,
    PostureTarget,
    StiffnessDampingGains,
    VectorOffsetTarget,
    VectorSine,
    VectorSineTarget,
    VectorTarget,
    VectorValueTarget,
    VectorWaypoint,
    VectorWaypointsTarget,
)

# The tagged unions (`AnyGains`, `Behavior`, ...) are built at run time; a static checker sees
# values, so their use in annotations is not checked here.
# pyright: reportInvalidTypeForm=false

__all__ = [
    "AXES_CHOICES",
    "BEHAVIOR_TYPES",
    "JSON_SCHEMA_DIALECT",
    "JSON_SCHEMA_TITLE",
    "MAX_DURATION",
    "AnyGains",
    "Behavior",
    "BehaviorBase",
    "BehaviorFile",
    "ComBehavior",
    "DistanceBehavior",
    "EffortBehavior",
    "FrequencyGains",
    "Gains",
    "Initial",
    "JointLimitsBehavior",
    "JointOffsetTarget",
    "JointSine",
    "JointSineTarget",
    "JointValueTarget",
    "JointWaypoint",
    "JointWaypointsTarget",
    "KeyframeTarget",
    "LookAtBehavior",
    "Obstacle",
    "ObstacleBehavior",
    "OrientationBehavior",
    "PoseBehavior",
    "PositionBehavior",
    "PostureBehavior",
    "PostureTarget",
    "Push",
    "StiffnessDampingGains",
    "VectorOffsetTarget",
    "VectorSine",
    "VectorSineTarget",
    "VectorTarget",
    "VectorValueTarget",
    "VectorWaypoint",
    "VectorWaypointsTarget",
    "behavior_json_schema",
    "load_behavior_spec",
]

JSON_SCHEMA_DIALECT = "https://json-schema.org/draft/2020-12/schema"
JSON_SCHEMA_TITLE = "wbcspec behavior file"

# The longest simulation a file (or `--duration`) may ask for [s]: an hour at 1 kHz.
MAX_DURATION = 3600


# --------------------------------------------------------------------------------------------
# File-level settings
# --------------------------------------------------------------------------------------------


class Initial(_Model):
    """Initial state of the robot at the start of the simulation."""

    keyframe: Name | None = Field(
        default=None,
        description="Name of a keyframe of the robot model to start from (applied before "
        "'joints').",
    )
    joints: dict[str, Bounded] = Field(
        default_factory=dict,
        description="Initial joint values: MuJoCo joint name -> value [rad] (or [m] for slide "
        "joints). Overrides the keyframe.",
    )
    base_position: Vec3 | None = Field(
        default=None, description="Initial position of a floating base [x, y, z] in world [m]."
    )
    base_orientation: Quaternion | None = Field(
        default=None,
        description="Initial orientation of a floating base as a quaternion [w, x, y, z] "
        "(normalised on load).",
    )


_SIZE_LAYOUTS = {
    "sphere": "[radius]",
    "box": "[hx, hy, hz] (half sizes)",
    "capsule": "[radius, half_length]",
}


class Obstacle(_Model):
    """A static obstacle added to the scene, to be avoided by 'obstacle' behaviors."""

    name: Name = Field(description="Unique name, referred to by 'obstacle' behaviors.")
    shape: Literal["sphere", "box", "capsule"] = Field(description="Geometric shape.")
    position: Vec3 = Field(description="Center [x, y, z] in world [m].")
    size: list[Annotated[FiniteFloat, Field(gt=0, le=100)]] = Field(
        min_length=1,
        max_length=3,
        description="Sizes [m]: sphere [radius]; box [hx, hy, hz] half sizes; capsule "
        "[radius, half_length].",
    )
    orientation: Quaternion = Field(
        default=[1.0, 0.0, 0.0, 0.0],
        description="Orientation as a quaternion [w, x, y, z] (normalised on load).",
    )
    rgba: Rgba = Field(
        default=[0.9, 0.3, 0.2, 0.6],
        description="Display color [red, green, blue, alpha], each in [0, 1].",
    )

    def _problems(self) -> list[Problem]:
        expected_length = len(_SIZE_LAYOUTS[self.shape].split(","))
        if len(self.size) != expected_length:
            return [
                (
                    ("size",),
                    f"a {self.shape} needs {expected_length} size value"
                    f"{'s' if expected_length > 1 else ''} {_SIZE_LAYOUTS[self.shape]}, "
                    f"got {len(self.size)}",
                )
            ]
        return []


class Contact(_Model):
    """A support of a floating base: a frame on a sole in flat contact, or a point contact."""

    frame: Name = Field(description="Name of the robot site (or body) at the contact.")
    type: Literal["flat", "point"] = Field(
        default="flat",
        description="flat: the frame lies on a flat sole (a box, mesh or plane face), which "
        "carries a force and a moment; point: a force at the frame's origin only (a sphere or "
        "capsule foot).",
    )
    friction: Positive | None = Field(
        default=None,
        le=10.0,
        description="Coulomb friction coefficient against the floor (rubber on concrete is about "
        "1); none: the model's.",
    )


class Push(_Model):
    """An external force applied to a robot body for a while (a disturbance)."""

    body: Name = Field(description="Name of the robot body that is pushed.")
    force: Force = Field(description="Force [fx, fy, fz] in world axes [N].")
    start: NonNegative = Field(description="Time at which the push starts [s].")
    duration: Positive = Field(description="How long the push lasts [s].")
    point: BodyOffset = Field(
        default=[0.0, 0.0, 0.0],
        description="Point of application as an offset in the body frame [m].",
    )


# --------------------------------------------------------------------------------------------
# Behaviors: one model per registered type
# --------------------------------------------------------------------------------------------


def _behavior_type(value: Any) -> str | None:
    if isinstance(value, BehaviorBase):
        return value.type
    # A `type` written as a list or mapping is no type (and unhashable: not a dict key).
    if isinstance(value, dict) and isinstance(value.get("type"), str):
        return value["type"] if value["type"] in type_names() else None
    return None


def _behavior_union() -> Any:
    """The union of the registered types' spec models, chosen by their ``type`` field, in
    registration order."""
    models = {name: kind.spec for name, kind in behavior_types().items()}
    return Annotated[
        functools.reduce(
            operator.or_,
            [Annotated[model, Tag(tag)] for tag, model in models.items()],
        ),
        Discriminator(
            _behavior_type,
            custom_error_type=BEHAVIOR_TYPE_ERROR,
            custom_error_message="a behavior needs a 'type', one of: " + ", ".join(models),
        ),
    ]


BEHAVIOR_TYPES = type_names()
"""The registered behavior types (`wbcspec.tasks.registry`), as the schema was last built."""
Behavior = _behavior_union()
"""Any behavior; the model is chosen by the ``type`` field."""


class Limits(_Model):
    """How the joints' ranges and speeds are held (always: every limited joint is bounded)."""

    joint_margin: FiniteFloat = Field(
        default=0.005,
        ge=0.0,
        le=0.2,
        description="Distance inside each joint's range that the bound holds [rad or m]; 0 holds "
        "the range itself.",
    )
    max_joint_speed: FiniteFloat = Field(
        default=8.0,
        gt=0.0,
        le=30.0,
        description="Speed limit of every joint [rad/s or m/s] (a model's own lower velocity "
        "limit is kept); at most the 30 rad/s beyond which a run counts as diverged.",
    )


# Phases are built of the behavior models above; `wbcspec.behavior_file.phases` holds them and their checks.
from wbcspec.behavior_file.phases import Phase, complete_json_schema, sequence_problems  # noqa: E402


class BehaviorFile(_Model):
    """A whole-body controller specification: a robot, a scenario and prioritized behaviors."""

    name: Name = Field(description="Name of the specification.")
    description: str = Field(default="", description="Free text describing the specification.")
    robot: Name = Field(
        default="humanoid",
        description="A bundled robot name, or the path of an MJCF file relative to this file.",
    )
    base: Literal["fixed", "floating"] = Field(
        default="fixed", description="Whether the robot's base is fixed or floating."
    )
    duration: FiniteFloat = Field(gt=0, le=MAX_DURATION, description="Simulated duration [s].")
    rate: FiniteFloat | None = Field(
        default=None,
        description="Control rate [Hz]: a whole number of simulator steps per period, at least "
        "50 Hz; default the fastest such rate not above 1000 Hz (`wbc inspect` lists them).",
    )
    timestep: Annotated[FiniteFloat, Field(ge=1e-5, le=0.01)] | None = Field(
        default=None,
        description="The simulator's step [s], replacing the model's (MuJoCo's `timestep`).",
    )
    controller: ControllerName = Field(
        default="dynamically_consistent",
        description="The controller: the paper's dynamically consistent one or its eq. (28), "
        "or the field's weighted QP (priorities as weights) or hierarchical QP (one QP per "
        "priority, Euclidean metric).",
    )
    initial: Initial = Field(default_factory=Initial, description="Initial state of the robot.")
    obstacles: list[Obstacle] = Field(default=[], description="Static obstacles in the scene.")
    contacts: list[Name | Contact] | None = Field(
        default=None,
        description="The supports (floating base): names of robot sites in flat contact with "
        "the floor, or contact entries (frame, type, friction); none: both feet.",
    )
    pushes: list[Push] = Field(default=[], description="External pushes applied to the robot.")
    limits: Limits = Field(
        default_factory=Limits,
        description="Joint ranges and speeds, held as hard bounds under every behavior.",
    )
    behaviors: list[Behavior] = Field(
        min_length=1, description="The behaviors, in any order (priority decides)."
    )
    phases: list[Phase] = Field(
        default=[],
        description="A sequence: named phases, each changing the stack of the one listed before "
        "it (the first changes 'behaviors') and ending on a condition.",
    )

    @field_validator("behaviors")
    @classmethod
    def _unique_behavior_names(cls, behaviors: list[BehaviorBase]) -> list[BehaviorBase]:
        # A field validator (not a model one) so this runs even when other fields are invalid.
        names = [behavior.name for behavior in behaviors]
        problems = _duplicates(names, (), "behavior name")
        _raise_problems(cls.__name__, [((*loc, "name"), message) for loc, message in problems])
        return behaviors

    @field_validator("obstacles")
    @classmethod
    def _unique_obstacle_names(cls, obstacles: list[Obstacle]) -> list[Obstacle]:
        names = [obstacle.name for obstacle in obstacles]
        problems = _duplicates(names, (), "obstacle name")
        _raise_problems(cls.__name__, [((*loc, "name"), message) for loc, message in problems])
        return obstacles

    def _problems(self) -> list[Problem]:
        obstacle_names = [obstacle.name for obstacle in self.obstacles]
        problems: list[Problem] = []
        for index, behavior in enumerate(self.behaviors):
            # Whatever the type, a behavior's `obstacles` name obstacles of this file.
            if not getattr(behavior, "obstacles", None):
                continue
            problems += [
                (
                    ("behaviors", index, "obstacles", position),
                    unknown_name_message("obstacle", name, obstacle_names),
                )
                for position, name in enumerate(behavior.obstacles)
                if name not in obstacle_names
            ]
        return problems + sequence_problems(self)


# --------------------------------------------------------------------------------------------
# JSON Schema
# --------------------------------------------------------------------------------------------


def behavior_json_schema() -> dict[str, Any]:
    """Returns the JSON Schema of behavior files (for editors and external validators).

    Returns:
        The schema of :class:`BehaviorFile`, with ``$schema`` and ``title`` set.
    """
    schema = BehaviorFile.model_json_schema()
    schema.pop("title", None)
    complete_json_schema(schema)
    # Dialect and title first, for whoever opens the file.
    return {"$schema": JSON_SCHEMA_DIALECT, "title": JSON_SCHEMA_TITLE, **schema}


# --------------------------------------------------------------------------------------------
# Loading with user-facing errors
# --------------------------------------------------------------------------------------------


_ModelT = typing.TypeVar("_ModelT", bound=BaseModel)


def load_behavior_spec(path: Path) -> tuple[BehaviorFile, YamlDocument]:
    """Loads and validates a behavior file.

    Args:
        path: The YAML file.

    Returns:
        The validated specification, and the YAML document (for the positions of its values, to
        locate problems found later, e.g. a frame missing from the robot model).

    Raises:
        SpecError: With one ``file:line:col: field: message`` diagnostic per problem, all of them
            at once.
    """
    document = load_yaml_source(Path(path))
    return validate_behavior_document(document), document


def validate_behavior_document(document: YamlDocument) -> BehaviorFile:
    """Validates a parsed behavior file (or a mapping made from one, such as a sweep's point).

    Args:
        document: The data and where each value was written.

    Returns:
        The validated specification.

    Raises:
        SpecError: With one diagnostic per problem, located through the document.
    """
    return validate_document(BehaviorFile, document)


def validate_document(model: type[_ModelT], document: YamlDocument) -> _ModelT:
    """Validates a parsed YAML file against a model, with the behavior files' error messages.

    Args:
        model: The root model (`BehaviorFile`, or another file format such as a sweep file's).
        document: The data and where each value was written.

    Returns:
        The validated model.

    Raises:
        SpecError: With one ``file:line:col: field: message`` diagnostic per problem.
    """
    try:
        return model.model_validate(document.data)
    except ValidationError as error:
        diagnostics = [diagnostic(details, document, model) for details in error.errors()]
        raise SpecError(document.file, in_file_order(diagnostics)) from None


def _rebuild_behavior_models() -> None:
    """Rebuilds the union of behaviors, and the models holding it, after a type is registered
    or removed (a plugin's type, a test's throw-away one)."""
    global BEHAVIOR_TYPES, Behavior
    BEHAVIOR_TYPES = type_names()
    Behavior = _behavior_union()
    for model, field in ((Phase, "add"), (BehaviorFile, "behaviors")):
        model.model_fields[field].annotation = list[Behavior]
        model.model_rebuild(force=True)


on_change(_rebuild_behavior_models)


if __name__ == "__main__":
    # `python -m wbcspec.behavior_file.schema > schema/behavior.schema.json` regenerates the schema file.
    print(json.dumps(behavior_json_schema(), indent=2))
