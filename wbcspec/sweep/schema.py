"""The schema of sweep files: which behavior file, what to vary, how to combine, what to keep.

A sweep file is YAML, read by the behavior files' loader (every value's line and column kept) and
validated by the same converter of pydantic errors, so a mistake is reported as
``FILE:LINE:COL: field.path: message``. Example::

    sweep: ../behaviors/paper/elbow_oscillation.yaml   # relative to this file
    design: grid                                       # grid, zip or random
    parameters:
      - path: controller
        values: [dynamically_consistent, non_dynamically_consistent]
      - path: behaviors.left_elbow.gains.frequency     # a behavior by its name, or its index
        range: {start: 1, stop: 10, count: 5, scale: log}
    metrics: [behaviors.left_elbow.rms_error]
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, FiniteFloat, StrictInt

from wbcspec.behavior_file.schema import validate_document
from wbcspec.behavior_file.yaml_source import YamlDocument, load_yaml_source

__all__ = [
    "Derived",
    "Parameter",
    "PolarForm",
    "RandomDistribution",
    "Range",
    "SweepFile",
    "is_sweep_document",
    "load_sweep_file",
]

SWEEP_KEY = "sweep"
"""The top-level key that makes a YAML file a sweep file (its value: the behavior file)."""


class _Model(BaseModel):
    # As the behavior files': unknown fields refused, no coercion of "1.0" into a number.
    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False)


class Range(_Model):
    """Evenly spaced values from start to stop, both included."""

    start: FiniteFloat = Field(description="First value.")
    stop: FiniteFloat = Field(description="Last value.")
    count: StrictInt = Field(description="Number of values (1 gives start alone).")
    scale: Literal["linear", "log"] = Field(
        default="linear", description="Spacing: linear, or log (equal ratios; start, stop > 0)."
    )


class RandomDistribution(_Model):
    """A seeded random value, drawn anew for every point and every repeat."""

    distribution: Literal["uniform", "loguniform", "normal"] = Field(
        description="uniform in [low, high], log-uniform in [low, high] (low > 0), or normal."
    )
    low: FiniteFloat | None = Field(default=None, description="Lower bound (uniform forms).")
    high: FiniteFloat | None = Field(default=None, description="Upper bound (uniform forms).")
    mean: FiniteFloat | None = Field(default=None, description="Mean (normal).")
    std: FiniteFloat | None = Field(default=None, description="Standard deviation (normal).")


class Parameter(_Model):
    """One varied quantity: a value of the behavior file, or a named input of derived fields."""

    path: str | None = Field(
        default=None,
        description="Dotted path into the behavior file, e.g. 'pushes.0.force' or "
        "'behaviors.left_elbow.gains.frequency' (a list entry by index or by its name). "
        "Without a path the parameter is only an input of 'derived' fields.",
    )
    name: str | None = Field(
        default=None, description="Column name in the results (default: the path)."
    )
    values: list[Any] | None = Field(default=None, description="The values, as listed.")
    range: Range | None = Field(default=None, description="Evenly spaced numbers.")
    random: RandomDistribution | None = Field(default=None, description="Seeded random draws.")


class PolarForm(_Model):
    """A horizontal vector from a direction and a length: [m cos a, m sin a, z]."""

    angle_deg: str = Field(description="Parameter giving the direction a [deg] from +x to +y.")
    magnitude: str = Field(description="Parameter giving the length m.")
    z: FiniteFloat = Field(default=0.0, description="Vertical component.")


class Derived(_Model):
    """A field of the behavior file set from parameters rather than listed values."""

    path: str = Field(description="Dotted path into the behavior file.")
    value: str | None = Field(
        default=None, description="A parameter whose value the field takes (one value, two fields)."
    )
    polar: PolarForm | None = Field(
        default=None, description="A horizontal vector from a direction and a magnitude."
    )


class SweepFile(_Model):
    """Many runs of one behavior file with some of its values varied."""

    sweep: str = Field(description="The behavior file to vary, relative to this file.")
    description: str = Field(default="", description="Free text.")
    design: Literal["grid", "zip", "random"] = Field(
        default="grid",
        description="grid: every combination of the parameters' values; zip: the i-th value of "
        "each; random: 'samples' points, each parameter drawn from its values or range.",
    )
    samples: StrictInt | None = Field(default=None, description="Points of a random design.")
    seed: StrictInt = Field(default=0, description="Seed of every random draw of the sweep.")
    repeats: StrictInt = Field(
        default=1,
        ge=1,
        description="Runs of each point; random-distribution parameters are drawn anew for each.",
    )
    parameters: list[Parameter] = Field(min_length=1, description="The varied quantities.")
    derived: list[Derived] = Field(default=[], description="Fields set from the parameters.")
    metrics: list[str] | None = Field(
        default=None,
        description="Run metrics to keep, as dotted paths into `wbc run --metrics`'s JSON "
        "(default: diverged, fell and every behavior's rms_error and max_error).",
    )


def is_sweep_document(document: YamlDocument) -> bool:
    """Whether a parsed YAML file is a sweep file (it names a behavior file under `sweep`)."""
    return SWEEP_KEY in document.data


def load_sweep_file(path: Path) -> tuple[SweepFile, YamlDocument]:
    """Reads and validates a sweep file's structure (its values are checked by `design`).

    Raises:
        SpecError: every structural problem, each with its FILE:LINE:COL.
    """
    document = load_yaml_source(Path(path))
    return validate_document(SweepFile, document), document
