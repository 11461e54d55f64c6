"""A support's contact with the floor: its sole, found from the model's geometry, and the
bounds an admissible wrench meets on it; the supports' polygon and the capture point.

**Admissible wrench.** Per support, in its sole's axes (R the support frame's rotation,
f_l = Rᵀ f, m_l = Rᵀ m about the frame's origin; the sole's plane lies a depth d below the frame
along its z axis, d = 0 for a frame on its sole and the ankle's height for a URDF's ankle frame,
so the moment about the point of the sole under the frame is m_s = m_l + d e_z × f_l =
(m_x − d f_y, m_y + d f_x, m_z)):

* unilateral: f_z ≥ f_min (a small minimum normal force, so a foot never unloads to nothing);
* friction, a pyramid inside the cone: |f_x|, |f_y| ≤ μ' f_z with μ' = κ_f μ / √2 (κ_f =
  `FRICTION_MARGIN`: a lightly loaded sole creeps on MuJoCo's soft contacts well inside the cone);
* centre of pressure p = (−m_s,y / f_z, m_s,x / f_z) inside the sole's rectangle shrunk by κ
  (`BOUND_MARGIN`):
  c_x − κ X ≤ p_x ≤ c_x + κ X and the same in y (X, Y its half sizes, c its centre);
* yaw moment: |m_z| ≤ μ' κ min(X, Y) f_z, a conservative bound on what friction allows.

A point contact has the first two only (a force, no moment), in world axes (the floor's normal z,
whatever the tilt of its frame). Every row is linear in f: G f ≤ g.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Literal

import mujoco
import numpy as np

from wbcspec.tasks import PoseTask

SupportKind = Literal["flat", "point"]

# Margin κ on the friction pyramid and the sole's footprint: the planned wrench stays this far
# inside what the floor and the sole allow, so model errors do not tip it over the edge.
BOUND_MARGIN = 0.9
# Margin on the friction pyramid: a sole loaded lightly slides on MuJoCo's soft contacts well
# before the cone's edge, so the planned tangential force keeps further inside it.
FRICTION_MARGIN = 0.6
# Smallest normal force a support is asked for [N].
MIN_NORMAL_FORCE = 10.0


@dataclass(frozen=True)
class Sole:
    """A support's contact with the floor, in its frame's axes.

    Attributes:
        kind: "flat" (a sole: force and moment) or "point" (a force only).
        friction: Coulomb friction coefficient μ between the sole and the floor.
        half_size: (X, Y) half sizes of the sole's rectangle [m] (flat only).
        centre: (c_x, c_y) of the rectangle in the frame's x-y plane [m] (flat only).
        depth: d, how far the sole's plane lies below the frame along the frame's z axis [m]
            (flat only; 0 for a frame on its sole).
    """

    kind: SupportKind = "flat"
    friction: float = 1.0
    half_size: tuple[float, float] = (0.05, 0.05)
    centre: tuple[float, float] = (0.0, 0.0)
    depth: float = 0.0

    @property
    def dim(self) -> int:
        return 6 if self.kind == "flat" else 3

    def local_bounds(self, min_normal_force: float) -> tuple[np.ndarray, np.ndarray]:
        """(G_l, g): the bounds G_l [f_l; m_l] ≤ g in the sole's axes (see the module's notes)."""
        mu = FRICTION_MARGIN * self.friction / math.sqrt(2.0)
        rows = [
            [0.0, 0.0, -1.0],
            [1.0, 0.0, -mu],
            [-1.0, 0.0, -mu],
            [0.0, 1.0, -mu],
            [0.0, -1.0, -mu],
        ]
        if self.kind == "point":
            matrix = np.array(rows)
        else:
            x, y = (BOUND_MARGIN * size for size in self.half_size)
            cx, cy = self.centre
            yaw = mu * min(x, y)
            matrix = np.zeros((11, 6))
            matrix[:5, :3] = rows
            # p_x = −m_s,y / f_z ≤ c_x + X  ⇔  −m_y − d f_x − (c_x + X) f_z ≤ 0, and so on,
            # with the sole's moment m_s = (m_x − d f_y, m_y + d f_x, m_z) (the module's notes).
            d = self.depth
            matrix[5, [4, 0, 2]] = [-1.0, -d, -(cx + x)]
            matrix[6, [4, 0, 2]] = [1.0, d, cx - x]
            matrix[7, [3, 1, 2]] = [1.0, -d, -(cy + y)]
            matrix[8, [3, 1, 2]] = [-1.0, d, cy - y]
            matrix[9, [5, 2]] = [1.0, -yaw]
            matrix[10, [5, 2]] = [-1.0, -yaw]
        limits = np.zeros(len(matrix))
        limits[0] = -min_normal_force
        return matrix, limits


def support_frame_id(task) -> int:
    """The Pinocchio frame of a support task (a pose task for a sole, a point task for a point)."""
    translation = getattr(task, "translation", None)
    return translation.frame_id if translation is not None else task.frame_id


def support_soles(
    robot, supports: list, given: tuple = (), friction: float = 1.0, moment_arm: float = 0.05
) -> list[Sole]:
    """The supports' contacts: those `given` (one per support), else each support's own (a
    compiled file's support carries the contact it was validated as), else found from the
    model's geometry, else a square sole of half size `moment_arm` with `friction`.

    A support is flat when its task is a `PoseTask` (position and orientation), a point
    otherwise.
    """
    if given:
        if len(given) != len(supports):
            raise ValueError(f"{len(given)} soles for {len(supports)} supports in the settings")
        return list(given)
    soles = []
    for task in supports:
        if (sole := getattr(task, "sole", None)) is not None:
            soles.append(sole)
            continue
        kind = "flat" if isinstance(task, PoseTask) else "point"
        name = robot.model.frames[support_frame_id(task)].name
        try:
            soles.append(find_sole(robot.mj_model, name, kind))
        except SoleError:
            soles.append(Sole(kind, friction, (moment_arm, moment_arm)))
    return soles


# --- soles from the model's geometry --------------------------------------------------------

# A support frame within this of its sole's plane is on it (depth 0) [m].
SOLE_PLANE_TOLERANCE = 0.002
# A support frame farther than this from its sole's plane is refused: no foot's frame sits that
# far from its sole, a frame that does is not a foot's (a knee's, a shin's) [m].
MAX_SOLE_DEPTH = 0.15
# Geom vertices within this of the lowest one belong to the sole [m].
_SOLE_THICKNESS = 0.001
_ROUND = {
    int(mujoco.mjtGeom.mjGEOM_SPHERE): "sphere",
    int(mujoco.mjtGeom.mjGEOM_CAPSULE): "capsule",
    int(mujoco.mjtGeom.mjGEOM_ELLIPSOID): "ellipsoid",
    int(mujoco.mjtGeom.mjGEOM_CYLINDER): "cylinder",
}


class SoleError(ValueError):
    """A support whose geometry is not the contact it is declared as (the message says why)."""


def support_site_and_body(mj_model, name: str) -> tuple[np.ndarray, np.ndarray, int]:
    """(position, rotation) of a support frame in its MuJoCo body, and that body's id."""
    site = mujoco.mj_name2id(mj_model, mujoco.mjtObj.mjOBJ_SITE, name)
    if site >= 0:
        rotation = np.zeros(9)
        mujoco.mju_quat2Mat(rotation, mj_model.site_quat[site])
        return (
            mj_model.site_pos[site].copy(),
            rotation.reshape(3, 3),
            int(mj_model.site_bodyid[site]),
        )
    body = mujoco.mj_name2id(mj_model, mujoco.mjtObj.mjOBJ_BODY, name)
    return np.zeros(3), np.eye(3), int(body)


def colliding_geoms(mj_model, body: int) -> list[int]:
    """Geoms of a body that collide with something (non-zero contype or conaffinity)."""
    return [
        geom
        for geom in range(mj_model.ngeom)
        if mj_model.geom_bodyid[geom] == body
        and (mj_model.geom_contype[geom] or mj_model.geom_conaffinity[geom])
    ]


def _geom_name(mj_model, geom: int) -> str:
    name = mujoco.mj_id2name(mj_model, mujoco.mjtObj.mjOBJ_GEOM, geom)
    return f"'{name}'" if name else f"#{geom}"


def _geom_points(mj_model, geom: int) -> np.ndarray | None:
    """A flat-faced geom's vertices in its body's coordinates (None for a round geom)."""
    kind = mj_model.geom_type[geom]
    size = mj_model.geom_size[geom]
    if kind == mujoco.mjtGeom.mjGEOM_BOX:
        signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
        local = signs * size
    elif kind == mujoco.mjtGeom.mjGEOM_MESH:
        mesh = mj_model.geom_dataid[geom]
        start = mj_model.mesh_vertadr[mesh]
        local = np.asarray(mj_model.mesh_vert[start : start + mj_model.mesh_vertnum[mesh]], float)
    elif kind == mujoco.mjtGeom.mjGEOM_PLANE and size[0] > 0 and size[1] > 0:
        signs = np.array([[x, y, 0.0] for x in (-1, 1) for y in (-1, 1)])
        local = signs * size
    else:
        return None
    rotation = np.zeros(9)
    mujoco.mju_quat2Mat(rotation, mj_model.geom_quat[geom])
    return mj_model.geom_pos[geom] + local @ rotation.reshape(3, 3).T


def geom_friction(mj_model, geom: int) -> float:
    """μ of a geom against the ground as MuJoCo combines them (the larger of the two), over the
    static geoms it can touch; the geom's own where nothing static is found."""
    own = float(mj_model.geom_friction[geom, 0])
    static = np.flatnonzero(mj_model.body_weldid[mj_model.geom_bodyid] == 0)
    touching = [
        float(mj_model.geom_friction[other, 0])
        for other in static.tolist()
        if (mj_model.geom_contype[other] & mj_model.geom_conaffinity[geom])
        or (mj_model.geom_contype[geom] & mj_model.geom_conaffinity[other])
    ]
    return min((max(own, floor) for floor in touching), default=own)


def _lowest_points(mj_model, geom: int, position: np.ndarray, rotation: np.ndarray):
    """A round geom's lowest points in the support frame's axes: a sphere's one, a capsule's or
    cylinder's lying along the frame's x-y plane both ends of its lowest line (None otherwise)."""
    kind = int(mj_model.geom_type[geom])
    size = mj_model.geom_size[geom]
    geom_rotation = np.zeros(9)
    mujoco.mju_quat2Mat(geom_rotation, mj_model.geom_quat[geom])
    axes = rotation.T @ geom_rotation.reshape(3, 3)
    centre = rotation.T @ (mj_model.geom_pos[geom] - position)
    if kind == mujoco.mjtGeom.mjGEOM_SPHERE:
        return (centre - np.array([0.0, 0.0, size[0]]))[None, :]
    if kind in (mujoco.mjtGeom.mjGEOM_CAPSULE, mujoco.mjtGeom.mjGEOM_CYLINDER):
        axis = axes[:, 2]
        if abs(axis[2]) > 1e-3:
            return None
        bottom = centre - np.array([0.0, 0.0, size[0]])
        return np.array([bottom - size[1] * axis, bottom + size[1] * axis])
    return None


def find_sole(
    mj_model, name: str, kind: SupportKind = "flat", friction: float | None = None
) -> Sole:
    """The contact of the support frame `name`, found from its body's colliding geoms.

    A flat support's sole is the lowest face, in the frame's axes, of its body's geoms: the
    vertices of its box, mesh or plane geoms and the lowest points of its spheres and of its
    capsules lying flat, within 1 mm of the lowest; their bounding rectangle in the frame's x-y
    plane is the footprint, which must have an area (one sphere or one capsule has none). The
    frame may lie above that face's plane (a URDF's ankle frame): the sole's depth below it is
    recorded, 0 within `SOLE_PLANE_TOLERANCE`, and at most `MAX_SOLE_DEPTH`. A point support takes
    friction from its body's geoms only.

    Raises:
        SoleError: no colliding geom; a round foot with no flat footprint for a flat support;
            a tilted face; a frame below its sole or more than `MAX_SOLE_DEPTH` above it.
    """
    position, rotation, body = support_site_and_body(mj_model, name)
    geoms = colliding_geoms(mj_model, body) if body >= 0 else []
    if not geoms:
        raise SoleError(f"support '{name}' has no colliding geom on its body to stand on")
    mu = friction
    if kind == "point":
        if mu is None:
            mu = min(geom_friction(mj_model, geom) for geom in geoms)
        return Sole("point", mu)
    candidates = []
    for geom in geoms:
        points = _geom_points(mj_model, geom)
        if points is not None:
            points = (points - position) @ rotation
        else:
            points = _lowest_points(mj_model, geom, position, rotation)
        if points is not None:
            candidates.append((geom, points))
    usable = {geom for geom, _ in candidates}
    found = ", ".join(
        f"a {_ROUND.get(int(mj_model.geom_type[geom]), 'flat-faced')} geom "
        f"{_geom_name(mj_model, geom)}"
        + ("" if geom in usable else " (its axis off the frame's x-y plane)")
        for geom in geoms
    )
    if not candidates:
        raise SoleError(
            f"support '{name}' stands on {found}, not a flat sole (a box, mesh or plane face); "
            "declare it as a point contact (type: point) to stand on it"
        )
    lowest = min(float(points[:, 2].min()) for _, points in candidates)
    sole_geoms = [
        (geom, points[points[:, 2] <= lowest + _SOLE_THICKNESS])
        for geom, points in candidates
        if points[:, 2].min() <= lowest + _SOLE_THICKNESS
    ]
    footprint = np.vstack([points for _, points in sole_geoms])
    described = ", ".join(_geom_name(mj_model, geom) for geom, _ in sole_geoms)
    low, high = footprint[:, :2].min(axis=0), footprint[:, :2].max(axis=0)
    extent = high - low
    if len(footprint) < 3 or extent.min() < 1e-3:
        if all(int(mj_model.geom_type[geom]) in _ROUND for geom, _ in sole_geoms):
            raise SoleError(
                f"support '{name}' stands on {found}, not a flat sole (a box, mesh or plane "
                "face, or round geoms whose lowest points span an area); declare it as a point "
                "contact (type: point) to stand on it"
            )
        raise SoleError(
            f"support '{name}': the lowest part of geom {described} in the frame's axes is an "
            "edge or a corner, not a face parallel to the frame's x-y plane (tilt the frame or "
            "the geom, or declare a point contact with type: point)"
        )
    if lowest > SOLE_PLANE_TOLERANCE or -lowest > MAX_SOLE_DEPTH:
        where = "above" if lowest < 0.0 else "below"
        raise SoleError(
            f"support frame '{name}' is {abs(lowest) * 1e3:.1f} mm {where} its sole (the lowest "
            f"points of geom {described}; a foot's frame is on its sole or at most "
            f"{MAX_SOLE_DEPTH * 1e3:.0f} mm above it); put the frame on the sole"
        )
    depth = 0.0 if abs(lowest) <= SOLE_PLANE_TOLERANCE else -lowest
    if mu is None:
        mu = min(geom_friction(mj_model, geom) for geom, _ in sole_geoms)
    return Sole(
        "flat",
        mu,
        (float(extent[0] / 2), float(extent[1] / 2)),
        (float((low[0] + high[0]) / 2), float((low[1] + high[1]) / 2)),
        float(depth),
    )


# --- the capture point ----------------------------------------------------------------------

GRAVITY = 9.81


def sole_corners(sole: Sole, rotation: np.ndarray, origin: np.ndarray) -> np.ndarray:
    """World corners of a support's footprint (its rectangle; a point contact's own point) [m]."""
    if sole.kind == "point":
        return origin[None, :].copy()
    return origin + local_corners(sole) @ rotation.T


@functools.lru_cache(maxsize=64)
def local_corners(sole: Sole) -> np.ndarray:
    """A flat sole's corners in its frame's axes [m], made once per sole (read-only)."""
    (x, y), (cx, cy) = sole.half_size, sole.centre
    local = np.array(
        [[cx + sx * x, cy + sy * y, -sole.depth] for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
    )
    local.setflags(write=False)
    return local


def _convex_hull(points: np.ndarray) -> np.ndarray:
    """Vertices of the convex hull of 2D points, counter-clockwise (Andrew's monotone chain).

    Points are rounded to a nanometre first, so that corners that are collinear up to rounding
    (the heels of two level soles) are taken as collinear and none of the hull's corners is
    lost to a sliver; collinear points are dropped.
    """
    unique = sorted(set(map(tuple, np.round(points, 9).tolist())))
    if len(unique) < 3:
        return np.array(unique, dtype=float).reshape(-1, 2)

    def cross(o, a, b) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    def chain(ordered) -> list:
        hull: list = []
        for point in ordered:
            while len(hull) >= 2 and cross(hull[-2], hull[-1], point) <= 1e-15:
                hull.pop()
            hull.append(point)
        return hull

    lower, upper = chain(unique), chain(unique[::-1])
    return np.array(lower[:-1] + upper[:-1])


def support_polygon(corners: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(n, b): the support polygon, the convex hull of the corners' ground projections, as the
    half-planes n_e · x ≤ b_e of its edges (n_e outward unit normals)."""
    hull = _convex_hull(corners[:, :2])
    if len(hull) < 3:
        raise ValueError("the supports' footprint has no area: no support polygon")
    # Each edge from a vertex to the next (np.roll's values, without its dispatch).
    edges = np.concatenate((hull[1:], hull[:1])) - hull
    # Counter-clockwise hull: the outward normal of edge e is e rotated by −90°.
    normals = np.empty_like(edges)
    normals[:, 0] = edges[:, 1]
    normals[:, 1] = -edges[:, 0]
    # ‖n_e‖ as np.linalg.norm(axis=1) computes it, √(Σ n²).
    normals /= np.sqrt((normals * normals).sum(axis=1))[:, None]
    return normals, np.einsum("ij,ij->i", normals, hull)


def polygon_margin(polygon: tuple[np.ndarray, np.ndarray], point: np.ndarray) -> float:
    """Signed distance [m] of a ground point to the polygon's nearest edge line (> 0 inside)."""
    normals, offsets = polygon
    return float(np.min(offsets - normals @ point[:2]))


def distance_to_edge(
    polygon: tuple[np.ndarray, np.ndarray], point: np.ndarray, direction: np.ndarray
) -> float:
    """How far [m] the ground point can move along the unit `direction` before it leaves the
    polygon (0 when it is outside already)."""
    normals, offsets = polygon
    approach = normals @ direction
    room = offsets - normals @ point[:2]
    ahead = approach > 1e-12
    return max(0.0, float(np.min(room[ahead] / approach[ahead])))


@dataclass(frozen=True)
class CaptureBound:
    """The largest push a stance absorbs without stepping, in one horizontal direction.

    With ω₀ = √(g / z_com), the instantaneous capture point ξ = x + ẋ / ω₀ must stay inside the
    support polygon: a velocity change Δv moves ξ by Δv / ω₀, so the largest is Δv = ω₀ d with d
    the distance from the CoM's ground projection to the polygon's edge along the push, and the
    largest impulse m ω₀ d.

    Attributes:
        angle: the push's direction [deg], counter-clockwise from +x (0 forwards, 90 left).
        distance: d [m].
        velocity: Δv = ω₀ d [m/s].
        impulse: m ω₀ d [N s].
    """

    angle: float
    distance: float
    velocity: float
    impulse: float


def capture_bounds(
    mass: float,
    com: np.ndarray,
    polygon: tuple[np.ndarray, np.ndarray],
    ground_height: float = 0.0,
    angles: tuple[float, ...] = tuple(range(0, 360, 45)),
) -> list[CaptureBound]:
    """The capture-point bound (`CaptureBound`) in each direction of `angles` [deg]."""
    omega = math.sqrt(GRAVITY / (com[2] - ground_height))
    bounds = []
    for angle in angles:
        direction = np.array([math.cos(math.radians(angle)), math.sin(math.radians(angle))])
        distance = distance_to_edge(polygon, com, direction)
        bounds.append(
            CaptureBound(float(angle), distance, omega * distance, mass * omega * distance)
        )
    return bounds
