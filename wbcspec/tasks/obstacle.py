"""`obstacle`: signed distances between robot bodies and static obstacles [m]."""

from __future__ import annotations

from typing import Annotated, Any, Literal

import mujoco
import numpy as np
import pinocchio as pin
from pydantic import Field, FiniteFloat

from wbcspec.robot import ObstacleGeometry, Robot
from wbcspec.state import RobotState
from wbcspec.tasks.base import (
    ACTIVATION_ZONE,
    Task,
    cross,
    point_drift,
    point_jacobian,
    tangent_basis,
)
from wbcspec.tasks.building import BuildContext, common
from wbcspec.tasks.fields import (
    Name,
    Problem,
    _duplicates,
)
from wbcspec.tasks.registry import BehaviorType, FiniteDifferenceCase, TypeDoc, register
from wbcspec.tasks.spec import BehaviorBase
from wbcspec.tasks.surface import curvature_acceleration, surface_patch
from wbcspec.tasks.targets import (
    _BARRIER_GAINS,
    AnyGains,
)
from wbcspec.trajectories import smoothstep_array

# The spec's tagged unions are built at run time (`wbcspec.tasks.fields._tagged_union`): a
# static checker sees values, so their use in annotations is not checked here.
# pyright: reportInvalidTypeForm=false


class ObstacleTask(Task):
    """Signed distance between robot bodies and static obstacles, kept above ``threshold`` [m].

    One row per (body, obstacle) pair: the signed distance d between the nearest of the body's
    geoms, A, and the obstacle geom, B (both convex), from MuJoCo's geometry
    (``mj_geomDistance``; negative when they overlap). The potential U = ½ K_p (threshold − d)²
    acts only inside the threshold; a row's activation rises smoothly from 0 at
    (1 + `ACTIVATION_ZONE`) threshold to 1 at the threshold. Distances are measured out to that
    edge of the zone: a row beyond it does not act, reads as at the edge, and has a zero
    Jacobian and drift (MuJoCo's distance search stops there, which keeps the far pairs cheap).

    **Kinematics.** Notation (world axes): p_r ∈ ∂A and p_o ∈ ∂B the witness points [m], with
    p_r − p_o = d n and n the unit normal from the obstacle to the robot (the outward normal of B
    at p_o, the inward one of A at p_r); P = I − n nᵀ projects on the tangent plane. The body
    moves with angular velocity ω [rad/s]; v_p and a_p = J̇_p v are the velocity [m/s] and the
    zero-joint-acceleration acceleration [m/s²] of the body point at p_r; u = P v_p;
    w = ω × n [1/s] is the rate at which n would turn if it were fixed on the body. The witness
    points slide over the surfaces: s_r = ṗ_r − v_p, s_o = ṗ_o [m/s], both tangent.

    * ḋ = nᵀ(ṗ_r − ṗ_o) = nᵀ v_p (the slides are tangent), so J = nᵀ J_p.
    * d̈ = ṅᵀ v_p + nᵀ d/dt v_p(p_r(t)) = nᵀ a_p + uᵀ ṅ + nᵀ(ω × s_r), since the body's velocity
      field read at a moving point changes by ω × s_r besides a_p. So
      ``d̈ = nᵀ J̇_p v + uᵀ ṅ − wᵀ s_r``  (the drift, at v̇ = 0).
    * ṅ and the slides follow from the surfaces' radii of curvature R [m] (inverse shape
      operators on the tangent plane; R = r I on a sphere of radius r, ∞ along a flat direction,
      0 across a sharp one): the tangent part of ṗ_r − ṗ_o = ḋ n + d ṅ gives
      d ṅ = u + s_r − s_o; B's normal turns as its witness slides, ṅ = R_B⁻¹ s_o; A's normal
      turns with the body and as its witness slides, ṅ = w − R_A⁻¹ s_r. Hence
      ``(d + R_A + R_B) ṅ = u + R_A w`` and
      ``d̈ = nᵀ J̇_p v + (u + R_A w)ᵀ (d + R_A + R_B)⁻¹ (u + R_A w) − wᵀ R_A w``  [m/s²].

    The cases (robot feature · obstacle feature):

    * vertex (R_A = 0) · sphere of radius r: d̈ = nᵀ a_p + ‖u‖² / (d + r); · box face (R_B = ∞):
      d̈ = nᵀ a_p (the witness point is fixed on the body).
    * face (R_A = ∞: ṅ = w, the normal turns with the body) · sphere: d̈ = nᵀ a_p + 2 uᵀw
      − (d + r) ‖w‖²; · box vertex (R_B = 0): d̈ = nᵀ a_p + 2 uᵀw − d ‖w‖².
    * edges (R = ∞ along, 0 across), capsule sides (∞ along the axis, the radius across),
      capsule caps and spheres (r I) and ellipsoids (R from the Hessian of Σ xᵢ²/aᵢ² at the
      witness point) in any combination: the same relations, solved per principal direction
      (`curvature_acceleration`). The robot's geom types of the bundled humanoid (box, capsule,
      ellipsoid) and the obstacle shapes (sphere, box, capsule) are all covered; other robot
      geom types (cylinders, meshes) are treated as a point fixed on the body (exact at their
      vertices only).

    Where A and B are flat along a common direction (parallel faces, an edge or a capsule axis
    parallel to a face or to another) the witness points are not unique and d has no second
    derivative: it has a kink as soon as the pair tilts. There no closed form exists; the
    least-squares, least-norm slides are used, exact while the pair does not tilt.

    Args:
        robot: the robot (for its MuJoCo geometry).
        body_names: robot bodies to keep away.
        obstacle_names: obstacle geoms.
        threshold: distance below which the potential acts [m].
    """

    type_name = "obstacle"
    unit = "m"

    def __init__(
        self,
        name: str,
        robot: Robot,
        body_names: list[str],
        obstacle_names: list[str],
        threshold: float,
        **kwargs,
    ) -> None:
        pairs = [(body, obstacle) for body in body_names for obstacle in obstacle_names]
        super().__init__(name, len(pairs), **kwargs)
        self.robot = robot
        self.threshold = threshold
        self.mj_data = mujoco.MjData(robot.mj_model)
        m = robot.mj_model
        self.pairs = []
        for body, obstacle in pairs:
            body_id = robot.mj_body_id(body)
            geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] == body_id]
            obstacle_geom = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, obstacle)
            frame_id = robot.model.getFrameId(body, pin.FrameType.BODY)
            self.pairs.append((geoms, obstacle_geom, frame_id))
        self._fromto = np.zeros(6)
        self._stamp: int | None = None
        self._distances = np.zeros(len(pairs))
        self._normals = np.zeros((len(pairs), 3))
        self._points = np.zeros((len(pairs), 3))
        # Per row: tangent basis, robot and obstacle surface patches, feature names.
        self._patches: list[tuple | None] = [None] * len(pairs)

    def _measure(self, state: RobotState) -> None:
        """Nearest distances, points and surface patches at the state (cached per state)."""
        stamp = state.revision
        if stamp == self._stamp:
            return
        self._stamp = stamp
        m, data = self.robot.mj_model, self.mj_data
        qpos, _ = self.robot.to_mujoco(state.q, state.v)
        data.qpos[:] = qpos
        mujoco.mj_kinematics(m, data)
        search = self.threshold * (1.0 + ACTIVATION_ZONE)
        for row, (geoms, obstacle_geom, _) in enumerate(self.pairs):
            best, nearest = np.inf, -1
            robot_point = obstacle_point = self._fromto[:3]  # set with `best` below
            for geom in geoms:
                distance = mujoco.mj_geomDistance(
                    m, data, geom, obstacle_geom, search, self._fromto
                )
                if distance < best:
                    best, nearest = distance, geom
                    robot_point, obstacle_point = self._fromto[:3].copy(), self._fromto[3:].copy()
            # p_r − p_o = d n with the signed d: dividing by d (not by the length) keeps n
            # pointing from the obstacle to the robot when they overlap.
            if not np.isfinite(best) or best >= search or abs(best) < 1e-12:
                self._distances[row] = min(best, search) if np.isfinite(best) else search
                self._normals[row] = 0.0
                self._points[row] = 0.0
                self._patches[row] = None
                continue
            normal = (robot_point - obstacle_point) / best
            normal /= np.linalg.norm(normal)
            self._distances[row] = best
            self._normals[row] = normal
            self._points[row] = robot_point
            tangent = tangent_basis(normal)
            robot_feature, *robot_patch = surface_patch(m, data, nearest, robot_point, tangent)
            obstacle_feature, *obstacle_patch = surface_patch(
                m, data, obstacle_geom, obstacle_point, tangent
            )
            self._patches[row] = (
                tangent,
                tuple(robot_patch),
                tuple(obstacle_patch),
                (robot_feature, obstacle_feature),
            )

    def distances(self, state: RobotState) -> np.ndarray:
        self._measure(state)
        return self._distances.copy()

    def contact_features(self, state: RobotState) -> list[tuple[str, str] | None]:
        """Per row, the features the witness points lie on (robot's, obstacle's), e.g.
        ("face", "sphere"); None for a row whose obstacle is out of reach."""
        self._measure(state)
        return [None if patch is None else patch[3] for patch in self._patches]

    def _point_kinematics(self, state: RobotState, row: int):
        frame_id = self.pairs[row][2]
        lever = self._points[row] - state.frame_translation(frame_id)
        return frame_id, lever

    def compute_jacobian(self, state: RobotState) -> np.ndarray:
        self._measure(state)
        jacobian = np.zeros((self.dim, state.nv))
        for row in range(self.dim):
            if self._patches[row] is None:  # out of range: its normal is zero
                continue
            frame_id, lever = self._point_kinematics(state, row)
            frame_jacobian = state.frame_jacobian(frame_id)
            jacobian[row] = self._normals[row] @ point_jacobian(frame_jacobian, lever)
        return jacobian

    def compute_drift(self, state: RobotState) -> np.ndarray:
        self._measure(state)
        drift = np.zeros(self.dim)
        for row in range(self.dim):
            normal, patch = self._normals[row], self._patches[row]
            if patch is None:  # no patch: the pair is out of range (its normal is zero)
                continue
            tangent, robot_patch, obstacle_patch, _ = patch
            frame_id, lever = self._point_kinematics(state, row)
            twist = state.frame_velocity(frame_id)
            omega = twist[3:]
            point_velocity = twist[:3] + cross(omega, lever)
            drift_of_point = point_drift(state.frame_drift(frame_id), omega, lever)
            drift[row] = normal @ drift_of_point + curvature_acceleration(
                self._distances[row],
                tangent,
                point_velocity,
                cross(omega, normal),
                robot_patch,
                obstacle_patch,
            )
        return drift

    def compute_error(self, state: RobotState, reference: np.ndarray | None) -> np.ndarray:
        self._measure(state)
        return np.maximum(0.0, self.threshold - self._distances)

    def compute_row_activation(self, state: RobotState) -> np.ndarray:
        self._measure(state)
        # Fully active at the threshold itself: inside, only this potential owns its direction.
        zone = ACTIVATION_ZONE * self.threshold
        depth = (self.threshold + zone - self._distances) / zone
        return smoothstep_array(depth)


# --- the spec: what a behavior file may say --------------------------------------------------


class ObstacleBehavior(BehaviorBase):
    """Keep robot bodies away from obstacles."""

    type: Literal["obstacle"] = Field(description="Kind of behavior.")
    bodies: list[Name] = Field(min_length=1, description="Names of the robot bodies to keep away.")
    obstacles: list[Name] = Field(
        min_length=1, description="Names of obstacles defined under 'obstacles'."
    )
    threshold: Annotated[FiniteFloat, Field(gt=0, le=10)] = Field(
        description="Distance below which the behavior acts [m]."
    )
    gains: AnyGains = Field(
        default=_BARRIER_GAINS,
        description="Barrier gains: {stiffness, damping} or {frequency, damping_ratio} "
        "(default 10 Hz, critically damped).",
    )

    def _problems(self) -> list[Problem]:
        return (
            super()._problems()
            + _duplicates(self.bodies, ("bodies",), "body")
            + _duplicates(self.obstacles, ("obstacles",), "obstacle")
        )


def build_obstacle(behavior: ObstacleBehavior, context: BuildContext) -> Task | None:
    robot = context.robot
    known = [
        context.known_name(("bodies", position), "body", body, robot.body_names)
        for position, body in enumerate(behavior.bodies)
    ]
    # Obstacle names are the file's own: the schema has checked them.
    if not all(known):
        return None
    return ObstacleTask(
        behavior.name,
        robot,
        list(behavior.bodies),
        list(behavior.obstacles),
        behavior.threshold,
        **common(behavior),
    )


_GAINS: dict[str, Any] = {"stiffness": 100.0, "damping": 20.0}  # of the finite-difference cases

# A sphere 5 cm beside the left hand's box at the humanoid's `stand` keyframe (the placements of
# every feature pair are checked in tests/test_tasks.py).
_SPHERE = ObstacleGeometry("fd_sphere", "sphere", (0.074, 0.359, 0.79), (0.05,))

register(
    BehaviorType(
        name="obstacle",
        spec=ObstacleBehavior,
        task=ObstacleTask,
        build=build_obstacle,
        finite_difference_case=FiniteDifferenceCase(
            {
                "obstacle": lambda robot: ObstacleTask(
                    "obstacle", robot, ["left_hand_link"], ["fd_sphere"], 0.1, **_GAINS
                )
            },
            obstacles=(_SPHERE,),
            near_keyframe=True,
            tolerance=10.0,
        ),
        doc=TypeDoc(
            coordinates="distance of robot bodies to obstacles [m]",
            potential="½ K_p (threshold − d)², only inside the threshold",
            target="—",
        ),
        is_barrier=True,
    )
)
