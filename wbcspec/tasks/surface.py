"""The second-order shape of convex geoms' surfaces at a witness point, for the obstacle
distance's drift (`wbcspec.tasks.obstacle.ObstacleTask`)."""

from __future__ import annotations

import eigenpy
import mujoco
import numpy as np

from wbcspec.tasks.base import cross

# Witness points within this distance of a box face count as lying on it (MuJoCo's convex
# solver places them to about 1e-7 m).
FEATURE_TOLERANCE = 1e-6


def surface_patch(
    model: mujoco.MjModel, data: mujoco.MjData, geom: int, point: np.ndarray, tangent: np.ndarray
) -> tuple[str, np.ndarray, np.ndarray]:
    """Second-order shape of a convex geom's surface at its witness point.

    The surface's outward normal N turns at the rate ṁ = K s when the point slides over it at
    s [m/s] (K the shape operator [1/m], K = R⁻¹ with R the radii of curvature [m]). The
    relation is returned as two 2 x 3 matrices (C, S) with C s = S ṁ for tangent s and ṁ, so
    that sharp features (R = 0: the point cannot slide, C = I, S = 0) and flat ones (R = ∞: the
    normal cannot turn, C = 0, S = I) need no infinities.

    Args:
        model, data: MuJoCo model and data after kinematics.
        geom: the geom.
        point: the witness point on its surface, world [m].
        tangent: orthonormal basis (2 x 3) of the tangent plane, world.

    Returns:
        The feature ("vertex", "edge", "face", "sphere", "cylinder", "ellipsoid" or "point" for
        geom types without a model, treated as a point fixed on the geom), C and S.
    """
    kind = model.geom_type[geom]
    size = model.geom_size[geom]
    rotation = data.geom_xmat[geom].reshape(3, 3)
    local = rotation.T @ (point - data.geom_xpos[geom])
    sharp = (tangent, np.zeros((2, 3)))
    if kind == mujoco.mjtGeom.mjGEOM_SPHERE:
        return "sphere", tangent, size[0] * tangent
    if kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
        if abs(local[2]) >= size[1]:
            return "sphere", tangent, size[0] * tangent
        return "cylinder", *_principal(tangent, rotation[:, 2], (np.inf, size[0]))
    if kind == mujoco.mjtGeom.mjGEOM_BOX:
        on_face = np.abs(local) >= size[:3] - FEATURE_TOLERANCE
        faces = int(np.count_nonzero(on_face))
        if faces >= 3:
            return "vertex", *sharp
        if faces == 2:
            edge = rotation[:, int(np.flatnonzero(~on_face)[0])]
            return "edge", *_principal(tangent, edge, (np.inf, 0.0))
        return "face", np.zeros((2, 3)), tangent
    if kind == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
        axes = size[:3]
        # The implicit surface Σ xᵢ²/aᵢ² = 1: gradient g = x/a², Hessian diag(1/a²), K = P H P/‖g‖.
        on_surface = local / np.sqrt(np.sum((local / axes) ** 2))
        gradient = on_surface / axes**2
        in_world = tangent @ rotation
        shape = (in_world / axes**2) @ in_world.T / np.linalg.norm(gradient)
        return "ellipsoid", shape @ tangent, tangent
    return "point", *sharp


def _principal(
    tangent: np.ndarray, direction: np.ndarray, radii: tuple[float, float]
) -> tuple[np.ndarray, np.ndarray]:
    """(C, S) of a surface with radius radii[0] along `direction` and radii[1] across it."""
    along = tangent.T @ (tangent @ direction)
    along /= np.linalg.norm(along)
    across = cross(cross(tangent[0], tangent[1]), along)
    rows_c, rows_s = [], []
    for unit, radius in zip((along, across), radii, strict=True):
        if np.isinf(radius):
            rows_c.append(np.zeros(3))
            rows_s.append(unit)
        else:
            rows_c.append(unit)
            rows_s.append(radius * unit)
    return np.array(rows_c), np.array(rows_s)


def curvature_acceleration(
    distance: float,
    tangent: np.ndarray,
    sliding_velocity: np.ndarray,
    normal_rotation: np.ndarray,
    robot_patch: tuple[np.ndarray, np.ndarray],
    obstacle_patch: tuple[np.ndarray, np.ndarray],
) -> float:
    """d̈ − nᵀ a_p: the part of the distance's acceleration due to the witness points moving.

    Solves for the normal's rate ṅ and the slides s_r, s_o (tangent-plane coordinates) from
    ``d ṅ = u + s_r − s_o``, ``C_o s_o = S_o ṅ`` and ``C_r s_r = S_r (w − ṅ)``, and returns
    ``uᵀ ṅ − wᵀ s_r`` (see `ObstacleTask`). Least squares, least norm when the two surfaces are
    flat along a common direction (parallel faces, edges or axes): there the witness points
    are not unique and d has no second derivative.

    Args:
        distance: d [m].
        tangent: basis of the tangent plane (2 x 3).
        sliding_velocity: u, the robot point's velocity [m/s] (world; its tangent part is used).
        normal_rotation: w = ω × n [1/s] (world).
        robot_patch, obstacle_patch: (C, S) of the two surfaces from `surface_patch`.
    """
    u = tangent @ sliding_velocity
    w = tangent @ normal_rotation
    robot_c, robot_s = (m @ tangent.T for m in robot_patch)
    obstacle_c, obstacle_s = (m @ tangent.T for m in obstacle_patch)
    # Unknowns [ṅ, s_r, s_o], two tangent coordinates each.
    system = np.zeros((6, 6))
    system[0, 0] = system[1, 1] = distance
    system[0, 2] = system[1, 3] = -1.0
    system[0, 4] = system[1, 5] = 1.0
    system[2:4, 0:2] = -obstacle_s
    system[2:4, 4:6] = obstacle_c
    system[4:6, 0:2] = robot_s
    system[4:6, 2:4] = robot_c
    right = np.zeros(6)
    right[0:2] = u
    right[4:6] = robot_s @ w
    # Least norm through Eigen's complete orthogonal decomposition (rank-revealing).
    solution = eigenpy.CompleteOrthogonalDecomposition(system).solve(right)
    normal_rate, robot_slide = solution[:2], solution[2:4]
    return float(u @ normal_rate - w @ robot_slide)
