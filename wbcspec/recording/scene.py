"""The world as the 3D view draws it: MuJoCo geoms as Rerun primitives, the framing of the
scene (floor size, camera), obstacle zones and the support polygon's hull."""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import mujoco
import numpy as np
import rerun as rr

from wbcspec.recording.meta import TaskMeta
from wbcspec.recording.paths import part

HULL_TOLERANCE = 1e-4
"""Support-polygon corners closer than this to the line of their neighbours are dropped [m]."""
PLANE_THICKNESS = 0.002
FLOOR_MARGIN = 0.6
"""The floor reaches this far beyond the scene's footprint [m]."""
FLOOR_ALPHA = 0.45
"""Opacity of the floor: the soles and anything below them stay visible."""
VISIBLE_GEOM_GROUPS = 3
"""Geoms in groups 0-2 are drawn (MuJoCo's viewer default); higher groups are collision-only."""
EYE_DIRECTION = np.array([1.0, 0.55, 0.3])
"""From the scene's centre towards the camera: in front (+x), to the left, a little above."""
EYE_DISTANCE = 1.45
"""Camera distance per metre of the scene's extent across the view (the robot fills most of it)."""
VIEW_ASPECT = 0.7
"""Width over height of a run's 3D view in the default blueprint (a comparison's views share
that width)."""
ROBOT_TINT = 0.55
"""In a comparison, the fraction of a geom's colour replaced by its controller's colour."""

_SOLID = rr.components.FillMode.Solid
_WIREFRAME = rr.components.FillMode.MajorWireframe
_DEFAULT_GEOM_RGBA = np.array([0.5, 0.5, 0.5, 1.0])


@dataclass(frozen=True)
class SceneFrame:
    """Where the scene is: the box around the robot and the obstacles at the initial state.

    Attributes:
        lower, upper: corners of the axis-aligned box [m].
        eye: camera position [m]; look_target: the point it looks at [m].
        floor_half: half extents (x, y) of the floor drawn for an infinite plane [m].
        floor_center: centre (x, y) of that floor [m].
    """

    lower: np.ndarray
    upper: np.ndarray
    eye: np.ndarray
    look_target: np.ndarray
    floor_half: np.ndarray
    floor_center: np.ndarray


def scene_frame(m: mujoco.MjModel, data: mujoco.MjData, aspect: float = VIEW_ASPECT) -> SceneFrame:
    """Frame the robot and the obstacles (not the floor) at the state of ``data``.

    Each drawn geom counts as its bounding sphere; the camera looks at the box's centre from
    `EYE_DIRECTION`. Seen from there the box spans a width w and a height h (its corners
    projected on the view's right and up axes); the camera stands `EYE_DISTANCE` max(h,
    w / aspect) away, so that a view of that shape (``aspect``: width over height) holds both.
    """
    drawn = [
        geom
        for geom in range(m.ngeom)
        if int(m.geom_type[geom]) != mujoco.mjtGeom.mjGEOM_PLANE
        and int(m.geom_group[geom]) < VISIBLE_GEOM_GROUPS
    ]
    if drawn:
        centres = np.array(data.geom_xpos[drawn], dtype=float)
        radii = np.array(m.geom_rbound[drawn], dtype=float)[:, None]
        lower = (centres - radii).min(axis=0)
        upper = (centres + radii).max(axis=0)
    else:
        lower, upper = -np.ones(3), np.ones(3)
    centre = 0.5 * (lower + upper)
    direction = EYE_DIRECTION / np.linalg.norm(EYE_DIRECTION)
    right = np.cross(direction, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, direction)
    corners = np.array(
        [
            [x, y, z]
            for x in lower[:1].tolist() + upper[:1].tolist()
            for y in (lower[1], upper[1])
            for z in (lower[2], upper[2])
        ]
    )
    width = float(np.ptp(corners @ right))
    height = float(np.ptp(corners @ up))
    size = max(height, width / aspect)
    half = 0.5 * (upper[:2] - lower[:2]) + FLOOR_MARGIN
    return SceneFrame(
        lower=lower,
        upper=upper,
        eye=centre + EYE_DISTANCE * size * direction,
        look_target=centre,
        floor_half=np.full(2, float(half.max())),
        floor_center=centre[:2],
    )


def convex_hull_2d(points: np.ndarray) -> np.ndarray:
    """Vertices of the convex hull of 2D points, counter-clockwise (Andrew's monotone chain).

    Repeated points and points within `HULL_TOLERANCE` of an edge are dropped; fewer than three
    distinct points come back as they are (a point or a segment).
    """
    # Sorted distinct points as tuples: for the few contacts of a tick, a fraction of the cost of
    # np.unique(axis=0), and what the chains below index.
    unique = sorted(set(map(tuple, np.asarray(points, dtype=float).reshape(-1, 2).tolist())))
    if len(unique) < 3:
        return np.array(unique, dtype=float).reshape(-1, 2)

    def keeps(o, corner, point) -> bool:
        # (corner − o) x (point − o) is the corner's distance to the right of o → point (outside
        # a counter-clockwise hull) times |point − o|: it stays if it sticks out that far.
        cross = (corner[0] - o[0]) * (point[1] - o[1]) - (corner[1] - o[1]) * (point[0] - o[0])
        return cross > HULL_TOLERANCE * math.hypot(point[0] - o[0], point[1] - o[1])

    def chain(ordered) -> list:
        hull: list = []
        for point in ordered:
            while len(hull) >= 2 and not keeps(hull[-2], hull[-1], point):
                hull.pop()
            hull.append(point)
        return hull

    lower = chain(unique)
    upper = chain(unique[::-1])
    return np.array(lower[:-1] + upper[:-1])


def xyzw(quat_wxyz: Iterable[float]) -> np.ndarray:
    """A MuJoCo quaternion (w, x, y, z) in Rerun's order (x, y, z, w)."""
    w, x, y, z = quat_wxyz
    return np.array([x, y, z, w], dtype=float)


def body_names(m: mujoco.MjModel) -> list[str]:
    return [
        mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, body) or f"body{body}"
        for body in range(m.nbody)
    ]


def geom_name(m: mujoco.MjModel, geom: int) -> str:
    return mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, geom) or f"geom{geom}"


def geom_color(m: mujoco.MjModel, geom: int) -> np.ndarray:
    """The geom's colour: its rgba, or its material's (times the texture's mean colour)."""
    rgba = np.array(m.geom_rgba[geom], dtype=float)
    material = int(m.geom_matid[geom])
    if material >= 0 and np.allclose(rgba, _DEFAULT_GEOM_RGBA):
        rgba = np.array(m.mat_rgba[material], dtype=float)
        textures = [int(t) for t in np.atleast_1d(m.mat_texid[material]) if t >= 0]
        if textures:
            rgba[:3] *= _texture_mean(m, textures[0])
    return rgba


def _texture_mean(m: mujoco.MjModel, texture: int) -> np.ndarray:
    start = int(m.tex_adr[texture])
    channels = int(m.tex_nchannel[texture])
    size = int(m.tex_width[texture]) * int(m.tex_height[texture]) * channels
    pixels = np.asarray(m.tex_data[start : start + size], dtype=float).reshape(-1, channels)
    if channels < 3 or not len(pixels):
        return np.ones(3)
    return pixels[:, :3].mean(axis=0) / 255.0


def geom_shape(
    m: mujoco.MjModel,
    geom: int,
    frame: SceneFrame,
    tint: tuple[int, int, int] | None = None,
):
    """The geom as a Rerun archetype in its own frame, or None when it is not drawn.

    Args:
        m: the model.
        geom: geom index.
        frame: the scene's framing (an infinite plane is drawn as a floor of its size).
        tint: a colour mixed into the robot's geoms (`ROBOT_TINT`), None to keep MuJoCo's.
    """
    if int(m.geom_group[geom]) >= VISIBLE_GEOM_GROUPS:
        return None
    rgba = geom_color(m, geom)
    if rgba[3] <= 0.0:
        return None
    kind = int(m.geom_type[geom])
    types = mujoco.mjtGeom
    if tint is not None and int(m.geom_bodyid[geom]) != 0:
        rgba[:3] = (1.0 - ROBOT_TINT) * rgba[:3] + ROBOT_TINT * np.array(tint) / 255.0
    if kind == types.mjGEOM_PLANE:
        rgba[3] = min(rgba[3], FLOOR_ALPHA)
    color = np.round(np.clip(rgba, 0.0, 1.0) * 255).astype(np.uint8)[None]
    size = np.array(m.geom_size[geom], dtype=float)
    if kind == types.mjGEOM_SPHERE:
        return rr.Ellipsoids3D(half_sizes=[[size[0]] * 3], colors=color, fill_mode=_SOLID)
    if kind == types.mjGEOM_ELLIPSOID:
        return rr.Ellipsoids3D(half_sizes=[size], colors=color, fill_mode=_SOLID)
    if kind == types.mjGEOM_CAPSULE:
        # Rerun capsules run from z = 0 to z = length; MuJoCo's are centred on the origin.
        return rr.Capsules3D(
            lengths=[2.0 * size[1]],
            radii=[size[0]],
            translations=[[0.0, 0.0, -size[1]]],
            colors=color,
            fill_mode=_SOLID,
        )
    if kind == types.mjGEOM_CYLINDER:
        return rr.Cylinders3D(
            lengths=[2.0 * size[1]],
            radii=[size[0]],
            centers=[[0.0, 0.0, 0.0]],
            colors=color,
            fill_mode=_SOLID,
        )
    if kind == types.mjGEOM_BOX:
        return rr.Boxes3D(half_sizes=[size], colors=color, fill_mode=_SOLID)
    if kind == types.mjGEOM_PLANE:
        # Sized to the scene, whatever MuJoCo's (often 10 m or infinite) extent: a floor that
        # dwarfs the robot makes the view frame the floor.
        half_z = 0.5 * PLANE_THICKNESS
        centre = np.zeros(3)
        if int(m.geom_bodyid[geom]) == 0:
            # The plane's own frame: its centre moves to below the scene.
            centre[:2] = frame.floor_center - m.geom_pos[geom][:2]
        centre[2] = -half_z
        return rr.Boxes3D(
            half_sizes=[[*frame.floor_half, half_z]],
            centers=[centre],
            colors=color,
            fill_mode=_SOLID,
        )
    if kind == types.mjGEOM_MESH:
        mesh = int(m.geom_dataid[geom])
        if mesh < 0:
            return None
        vertices = m.mesh_vert[m.mesh_vertadr[mesh] : m.mesh_vertadr[mesh] + m.mesh_vertnum[mesh]]
        faces = m.mesh_face[m.mesh_faceadr[mesh] : m.mesh_faceadr[mesh] + m.mesh_facenum[mesh]]
        return rr.Mesh3D(
            vertex_positions=np.array(vertices),
            triangle_indices=np.array(faces),
            albedo_factor=color[0],
        )
    return None  # heightfields, SDFs: not drawn


def zone_shape(m: mujoco.MjModel, geom: int, threshold: float, color: np.ndarray):
    """An obstacle's zone, the points within ``threshold`` of it, as a wireframe in its frame.

    Exact for spheres and capsules; a box's zone (a box with rounded edges) is drawn as the box
    grown by the threshold on every side.
    """
    size = np.array(m.geom_size[geom], dtype=float)
    kind = int(m.geom_type[geom])
    types = mujoco.mjtGeom
    style = {"colors": color, "fill_mode": _WIREFRAME, "line_radii": 0.0015}
    if kind == types.mjGEOM_SPHERE:
        return rr.Ellipsoids3D(half_sizes=[[size[0] + threshold] * 3], **style)
    if kind == types.mjGEOM_BOX:
        # Boxes3D calls its line radius `radii`.
        return rr.Boxes3D(
            half_sizes=[size + threshold], colors=color, fill_mode=_WIREFRAME, radii=0.0015
        )
    if kind == types.mjGEOM_CAPSULE:
        return rr.Capsules3D(
            lengths=[2.0 * size[1]],
            radii=[size[0] + threshold],
            translations=[[0.0, 0.0, -size[1]]],
            **style,
        )
    return None


def log_scene(
    stream: rr.RecordingStream,
    root: str,
    m: mujoco.MjModel,
    data: mujoco.MjData,
    body_paths: list[str],
    moving_bodies: list[int],
    frame: SceneFrame,
    color: tuple[int, int, int] | None,
    tasks: Iterable[TaskMeta],
) -> None:
    """The run's scene, static: the pose of every body welded to the world, every visible geom
    in its body's frame, and each obstacle behavior's zone around its obstacles.

    Args:
        stream: the recording stream.
        root: the run's entity root.
        m, data: the model and its data at the initial state (kinematics done).
        body_paths: per MuJoCo body its entity path.
        moving_bodies: the bodies that move (their poses are logged per step, not here).
        frame: the scene's framing (the floor's size).
        color: the run's colour in a comparison (None: MuJoCo's).
        tasks: the recorded behaviors (an obstacle behavior's zone is drawn).
    """
    log = stream.log
    # Bodies welded to the world never move: one static pose (independent of qpos).
    moving = set(moving_bodies)
    for body in range(1, m.nbody):
        if body not in moving:
            log(
                body_paths[body],
                rr.Transform3D(
                    translation=data.xpos[body],
                    quaternion=rr.Quaternion(xyzw=xyzw(data.xquat[body])),
                ),
                static=True,
            )
    for geom in range(m.ngeom):
        shape = geom_shape(m, geom, frame, color)
        if shape is None:
            continue
        path = f"{body_paths[int(m.geom_bodyid[geom])]}/{part(geom_name(m, geom))}"
        pose = rr.Transform3D(
            translation=m.geom_pos[geom], quaternion=rr.Quaternion(xyzw=xyzw(m.geom_quat[geom]))
        )
        log(path, pose, shape, static=True)
    for meta in tasks:
        if meta.threshold is None or not meta.obstacle_geoms:
            continue
        for geom in meta.obstacle_geoms:
            rgba = np.round(np.clip(geom_color(m, geom), 0, 1) * 255).astype(np.uint8)
            rgba[3] = 160
            shape = zone_shape(m, geom, meta.threshold, rgba[None])
            if shape is None:
                continue
            rotation = np.zeros(4)
            mujoco.mju_mat2Quat(rotation, data.geom_xmat[geom])
            log(
                f"{root}/scene/zones/{part(meta.name)}/{part(geom_name(m, geom))}",
                rr.Transform3D(
                    translation=data.geom_xpos[geom],
                    quaternion=rr.Quaternion(xyzw=xyzw(rotation)),
                ),
                shape,
                static=True,
            )
