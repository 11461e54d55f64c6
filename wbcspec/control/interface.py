"""What the controller's users see: its settings, its levels of behaviors and what one tick
returns."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from wbcspec.control.bounds import BoundSettings
from wbcspec.control.soles import MIN_NORMAL_FORCE, Sole
from wbcspec.control.supports import SupportForces
from wbcspec.core import DEFAULT_CORE, CoreName
from wbcspec.tasks import Task, TaskEvaluation


@dataclass(frozen=True)
class ControllerSettings:
    """Numerical choices of the controller.

    Attributes:
        rank_threshold: normalized singular value below which a direction is dropped; directions
            above ten times it are fully controlled.
        null_space_damping: joint-space damping [1/s] of whatever no behavior controls (with its
            gravity compensated), so free directions neither drift nor fall.
        friction: Coulomb friction coefficient assumed at the supports (for the cone check).
        singular_floor: normalized singular value below which a direction is commanded as if
            its singular value were this one (see the module's notes).
        support_moment_arm: length ℓ [m] that trades a support's moments against its forces
            when the contact wrenches are distributed (about the sole's half width).
        soles: per support its contact (sole footprint, friction, point or flat); empty: found
            from the model's geometry (`wbcspec.control.soles.find_sole`), or a square sole of half
            size ``support_moment_arm`` with ``friction`` where the geometry has none.
        min_normal_force: smallest normal force [N] an admissible wrench gives a support.
        contact_bounds: keep the support wrenches admissible (friction, unilateral, centre of
            pressure, yaw; `wbcspec.control.supports`); False takes the least-norm split always and only
            reports where it leaves the bounds.
        control_period: the period T [s] the torque is held for (the joint bounds read one
            tick ahead).
        bounds: torque and joint bounds (`wbcspec.control.bounds`), always enforced.
        core: the implementation of the descent's numeric steps (`wbcspec.core`): "compiled"
            (the C++ extension; the default when it is built) or "numpy" (the reference, the
            steps of `wbcspec.control.kernels`).
    """

    rank_threshold: float = 1e-3
    null_space_damping: float = 10.0
    friction: float = 1.0
    singular_floor: float = 0.05
    support_moment_arm: float = 0.05
    soles: tuple[Sole, ...] = ()
    min_normal_force: float = MIN_NORMAL_FORCE
    contact_bounds: bool = True
    control_period: float = 1e-3
    bounds: BoundSettings = field(default_factory=BoundSettings)
    core: CoreName = DEFAULT_CORE


@dataclass
class Level:
    """Behaviors that share one priority: stacked, traded off by their weights.

    Attributes:
        priority: the level's priority (−1: the supports).
        tasks: its behaviors.
        rows_scaled_alone: each row is normalized on its own, not with the rest of its
            behavior's rows (the supports: a constraint held exactly, whose rank and singular
            floor are decided on its rows' geometry; a foot's pose mixes metres with radians
            and the heavy directions of the whole robot with the light ones of an ankle, so that
            normalized as one behavior a humanoid's feet have a smallest σ of 0.07, a URDF
            humanoid's with light ankle links 0.015, under the singular floor; row by row
            0.45 and 0.53). A level controlled exactly gets the same force whatever its rows'
            scales; only its rank decisions change.
    """

    priority: int
    tasks: list[Task]
    rows_scaled_alone: bool = False

    @property
    def dim(self) -> int:
        return sum(task.dim for task in self.tasks)

    @property
    def names(self) -> list[str]:
        return [task.name for task in self.tasks]


@dataclass(slots=True)
class LevelDiagnostics:
    """What one level did at one tick.

    Attributes:
        priority: the level's priority.
        dim: acting rows (behaviors whose schedule has started, barrier rows inside their zone).
        rank: directions controlled (rank blend times barrier activation at least one half).
        dropped: directions the levels above leave no freedom for (rank blend below one half),
            whatever the rows' activation; rank + dropped < dim while a barrier is inactive.
        min_singular_value: smallest normalized singular value of the level's task-consistent
            Jacobian (0 for an empty level).
        torque: the generalized force this level contributes (n).

    While a behavior's schedule blends, dim, rank, dropped and min_singular_value describe the
    stack with it fully active, and torque is the level's share of the blended torque.
    """

    priority: int
    dim: int
    rank: int
    dropped: int
    min_singular_value: float
    torque: np.ndarray


@dataclass
class ControlOutput:
    """One controller tick.

    Attributes:
        torque: generalized force after saturation (n); zero on unactuated coordinates.
        commanded: before saturation.
        saturated: per coordinate, the torque was clipped to its actuator limit.
        levels: diagnostics, in priority order (the supports first on a floating base).
        evaluations: per behavior name, its evaluation (absent while its schedule has not begun).
        supports: expected contact wrenches on a floating base.
        bounds_active: an inequality (a torque, joint or contact bound) shaped this tick's
            torque; False means the torque is the paper's, unconstrained.
        stacks: the stacks the paper's descent solved at this tick: 1, or 2^m while m
            behaviors or barrier rows blend (`wbcspec.control.descent`); 1 for a QP
            controller.
    """

    torque: np.ndarray
    commanded: np.ndarray
    saturated: np.ndarray
    levels: list[LevelDiagnostics]
    evaluations: dict[str, TaskEvaluation]
    supports: SupportForces | None = None
    bounds_active: bool = False
    stacks: int = 1
