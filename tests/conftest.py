"""Shared fixtures of the model, task and controller tests.

Robots are loaded once per session (loading compiles the MJCF and builds the Pinocchio model).
Random states come from seeded numpy generators so every failure can be replayed exactly.
"""

from __future__ import annotations

import os

# The controller diagonalizes many small (≤ 40 x 40) matrices per tick. A multi-threaded BLAS
# makes each such call up to ~100 times slower on a loaded 2-core machine, so the tests run
# single-threaded BLAS (set before numpy is first imported; results are unchanged).
for _variable in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_variable, "1")

import functools  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pinocchio as pin  # noqa: E402
import pytest  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:  # let `pytest` run without installing the package
    sys.path.insert(0, str(ROOT))

from wbcspec.robot import ObstacleGeometry, Robot, load_robot  # noqa: E402

MODELS_DIR = Path(__file__).resolve().parent / "models"
TREE_MODEL = MODELS_DIR / "tree.xml"


@functools.cache
def cached_robot(
    name: str, base: str = "fixed", obstacles: tuple[ObstacleGeometry, ...] = ()
) -> Robot:
    """A robot loaded once per (name, base, obstacles)."""
    return load_robot(name, base, obstacles=list(obstacles))


class Helpers:
    """State sampling and small linear-algebra checks shared by the test files."""

    TREE_MODEL = TREE_MODEL

    @staticmethod
    def robot(name: str, base: str = "fixed", obstacles=()) -> Robot:
        return cached_robot(str(name), base, tuple(obstacles))

    @staticmethod
    def joint_indices(
        robot: Robot, names: list[str] | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """q and v indices of the named one-DOF joints (all joints when None)."""
        joints = robot.joints if names is None else [robot.joint(name) for name in names]
        return (
            np.array([joint.q_index for joint in joints], dtype=int),
            np.array([joint.v_index for joint in joints], dtype=int),
        )

    @staticmethod
    def random_state(
        robot: Robot,
        rng: np.random.Generator,
        speed: float = 1.0,
        margin: float = 0.0,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Pinocchio (q, v): joints uniform in their range, random base pose, random velocity.

        Args:
            speed: standard deviation of every velocity coordinate [rad/s, m/s].
            margin: keep joints this far inside their limits.
        """
        q = pin.neutral(robot.model)
        for joint in robot.joints:
            # A joint without limits (URDF's continuous) turns within one revolution.
            lower, upper = max(joint.lower, -np.pi), min(joint.upper, np.pi)
            q[joint.q_index] = rng.uniform(lower + margin, upper - margin)
        if robot.floating:
            q[0:3] = rng.uniform(-1.0, 1.0, 3) + np.array([0.0, 0.0, 1.0])
            quaternion = rng.normal(size=4)
            q[3:7] = quaternion / np.linalg.norm(quaternion)
        v = speed * rng.normal(size=robot.nv)
        return q, v

    @staticmethod
    def left_hand(robot: Robot, target=None, stiffness: float = 400.0, damping: float = 40.0):
        """The tests' usual task: a position task named "hand" on the left hand site."""
        from wbcspec.tasks import PointTask
        from wbcspec.trajectories import Hold

        return PointTask(
            "hand",
            robot.frame_id("left_hand"),
            stiffness=stiffness,
            damping=damping,
            target=Hold() if target is None else target,
        )

    @staticmethod
    def feet(robot: Robot) -> list:
        """Both feet as supports: pose tasks "support/left_foot" and "support/right_foot" held
        where they are (100 1/s², 20 1/s)."""
        from wbcspec.tasks import PoseTask
        from wbcspec.trajectories import Hold

        return [
            PoseTask(
                f"support/{foot}",
                robot.frame_id(foot),
                target=Hold(),
                stiffness=100.0,
                damping=20.0,
            )
            for foot in ("left_foot", "right_foot")
        ]

    @classmethod
    def hands_com_posture_levels(cls, robot: Robot) -> list:
        """The benchmark's four levels: left hand, right hand, CoM, posture over all joints."""
        from wbcspec.controller import Level
        from wbcspec.tasks import ComTask, PointTask, PostureTask
        from wbcspec.trajectories import Hold

        q_indices, v_indices = cls.joint_indices(robot)
        hand = {"stiffness": 400.0, "damping": 40.0}
        body = {"stiffness": 100.0, "damping": 20.0}
        return [
            Level(0, [PointTask("left_hand", robot.frame_id("left_hand"), target=Hold(), **hand)]),
            Level(
                1, [PointTask("right_hand", robot.frame_id("right_hand"), target=Hold(), **hand)]
            ),
            Level(2, [ComTask("com", target=Hold(), **body)]),
            Level(
                3,
                [PostureTask("posture", q_indices, v_indices, robot.nv, target=Hold(), **body)],
            ),
        ]

    @staticmethod
    def near_keyframe(
        robot: Robot,
        rng: np.random.Generator,
        spread: float = 0.1,
        speed: float = 0.3,
        key: str = "stand",
    ) -> tuple[np.ndarray, np.ndarray]:
        """A state near a keyframe: joints perturbed by ±spread (kept inside the limits)."""
        q, _ = robot.keyframe(key)
        q = q.copy()
        for joint in robot.joints:
            value = q[joint.q_index] + rng.uniform(-spread, spread)
            inner = 0.02 * (joint.upper - joint.lower)
            q[joint.q_index] = np.clip(value, joint.lower + inner, joint.upper - inner)
        v = speed * rng.normal(size=robot.nv)
        if robot.floating:
            v[:6] = 0.0
        return q, v

    @staticmethod
    def behaviors_and_forms(paths) -> list[tuple]:
        """Every behavior of the behavior files (as the schema validates them), with its
        target's form ("hold", "value", "sine", ...; None for a behavior without a target)."""
        from wbcspec.behavior_file.schema import load_behavior_spec

        pairs = []
        for path in paths:
            for behavior in load_behavior_spec(path)[0].behaviors:
                target = getattr(behavior, "target", None)
                form = target if target is None or isinstance(target, str) else target.form
                pairs.append((behavior, form))
        return pairs

    @staticmethod
    def relative_error(actual, expected, floor: float = 0.0) -> float:
        """‖actual − expected‖ / max(‖expected‖, floor) (Frobenius norms)."""
        actual = np.asarray(actual, dtype=float)
        expected = np.asarray(expected, dtype=float)
        scale = max(float(np.linalg.norm(expected)), floor)
        difference = float(np.linalg.norm(actual - expected))
        if scale == 0.0:
            return difference
        return difference / scale

    @staticmethod
    def assert_relative(actual, expected, rtol: float, floor: float = 0.0, what: str = "") -> None:
        error = Helpers.relative_error(actual, expected, floor)
        assert error <= rtol, f"{what}: relative error {error:.3e} > {rtol:.1e}"


@pytest.fixture(scope="session")
def helpers() -> type[Helpers]:
    return Helpers


@pytest.fixture(scope="session")
def humanoid_fixed() -> Robot:
    return cached_robot("humanoid", "fixed")


@pytest.fixture(scope="session")
def humanoid_floating() -> Robot:
    return cached_robot("humanoid", "floating")


@pytest.fixture(scope="session")
def tree_floating() -> Robot:
    return cached_robot(str(TREE_MODEL), "floating")
