"""`wbc robots` and `wbc inspect`: the bundled robots, and what a model holds."""

from __future__ import annotations

from typing import Annotated

import typer
from rich.table import Table

from wbcspec.cli.app import app, check_base, fail, out, say
from wbcspec.errors import WbcError


@app.command()
def robots() -> None:
    """List the bundled robots with their degrees of freedom."""
    from wbcspec.robot import bundled_robots, load_robot

    table = Table("robot", "actuated joints", "nv fixed", "nv floating", "file")
    for name, path in bundled_robots().items():
        fixed = load_robot(name, "fixed")
        floating = load_robot(name, "floating")
        table.add_row(
            name, str(int(fixed.actuated.sum())), str(fixed.nv), str(floating.nv), str(path)
        )
    out.print(table)


@app.command()
def inspect(
    robot: Annotated[
        str, typer.Argument(help="Bundled robot name or path to an MJCF or URDF file.")
    ],
    base: Annotated[str, typer.Option(help="Base: fixed or floating.")] = "fixed",
) -> None:
    """Print a robot's joints (limits, torque limits, springs, dampers), sites and bodies."""
    from wbcspec.robot import load_robot

    check_base(base)
    try:
        loaded = load_robot(robot, base)  # type: ignore[arg-type]
    except WbcError as error:
        raise fail(f"error: {error}") from None
    mass = sum(inertia.mass for inertia in loaded.model.inertias)
    say(
        f"{loaded.name} ({loaded.path}), base {loaded.base}: nq {loaded.nq}, nv {loaded.nv}, "
        f"{int(loaded.actuated.sum())} actuated, mass {mass:.1f} kg"
    )
    joints = Table(
        "joint",
        "kind",
        "v index",
        "lower",
        "upper",
        "torque limit",
        "armature",
        "spring",
        "damping",
    )
    springs = dict(zip(loaded.spring_v_indices.tolist(), loaded.spring_stiffness, strict=True))
    for joint in loaded.joints:
        stiffness = springs.get(joint.v_index, 0.0)
        damping = loaded.joint_damping[joint.v_index]
        joints.add_row(
            joint.name,
            joint.kind,
            str(joint.v_index),
            f"{joint.lower:.3f}",
            f"{joint.upper:.3f}",
            f"{joint.torque_limit:g}" if joint.torque_limit else "-",
            f"{joint.armature:g}",
            f"{stiffness:g}" if stiffness else "-",
            f"{damping:g}" if damping else "-",
        )
    out.print(joints)
    tendons = loaded.mj_model.ntendon  # a loaded robot's tendons are the force-free ones
    if tendons:
        say(f"tendons: {tendons}, exerting no force")
    sites = Table("site", "body", "position in body [m]")
    m = loaded.mj_model
    for index, name in enumerate(loaded.site_names):
        body = loaded.body_names[int(m.site_bodyid[index]) - 1] if m.site_bodyid[index] else "world"
        sites.add_row(name, body, " ".join(f"{x:+.3f}" for x in m.site_pos[index]))
    out.print(sites)
    bodies = Table("body", "parent", "mass [kg]")
    for index, name in enumerate(loaded.body_names, start=1):
        parent = int(m.body_parentid[index])
        bodies.add_row(
            name, loaded.body_names[parent - 1] if parent else "world", f"{m.body_mass[index]:.2f}"
        )
    out.print(bodies)
    if loaded.keyframe_names:
        say("keyframes: " + ", ".join(loaded.keyframe_names))
    say(_rates_line(float(m.opt.timestep)))
    out.print(_contact_geoms_table(loaded))
    out.print(_feet_table(loaded))


def _rates_line(timestep: float) -> str:
    """The simulator step and the control rates it allows (a file's `rate`)."""
    from wbcspec.behavior_file.compiler import allowed_rates, default_rate

    rates = allowed_rates(timestep)
    shown = ", ".join(f"{rate:.6g}" for rate in rates[:6])
    if len(rates) > 6:
        shown += f", …, {rates[-1]:.6g}"
    return (
        f"timestep {timestep * 1e3:g} ms; control rates (whole steps): {shown} Hz; "
        f"default {default_rate(timestep):.6g} Hz"
    )


def _feet_table(loaded) -> Table:
    """Frames that could serve as supports: sites and bodies on a flat sole (box, mesh or plane
    face, the frame on it), and round geoms' bodies for point contacts (`type: point`)."""
    import mujoco

    from wbcspec.supports import SoleError, colliding_geoms, find_sole

    m = loaded.mj_model
    table = Table("possible foot", "contact", "sole [cm]", "friction")
    names = loaded.site_names + [
        name for name in loaded.body_names if name not in loaded.site_names
    ]
    for name in names:
        try:
            sole = find_sole(m, name)
        except SoleError:
            continue
        x, y = sole.half_size
        size = f"{200 * x:.1f} x {200 * y:.1f}"
        if sole.depth:
            size += f", {100 * sole.depth:.1f} below"
        table.add_row(name, "flat", size, f"{sole.friction:g}")
    for body, body_name in enumerate(loaded.body_names, start=1):
        for geom in colliding_geoms(m, body):
            if m.geom_type[geom] == mujoco.mjtGeom.mjGEOM_SPHERE:
                radius = f"sphere r {100 * m.geom_size[geom][0]:.1f}"
                table.add_row(f"a site of {body_name} at its lowest point", "point", radius, "-")
    return table


def _contact_geoms_table(loaded) -> Table:
    """Geoms that can touch something (non-zero contype or conaffinity): the robot's and the
    world's (floor, obstacles)."""
    import mujoco

    m = loaded.mj_model
    table = Table("contact geom", "body", "shape", "size [m]", "contype/conaffinity")
    for geom in range(m.ngeom):
        if not (m.geom_contype[geom] or m.geom_conaffinity[geom]):
            continue
        body = int(m.geom_bodyid[geom])
        table.add_row(
            mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, geom) or f"geom {geom}",
            loaded.body_names[body - 1] if body else "world",
            mujoco.mjtGeom(int(m.geom_type[geom])).name.removeprefix("mjGEOM_").lower(),
            " ".join(f"{x:.3g}" for x in m.geom_size[geom]),
            f"{int(m.geom_contype[geom])}/{int(m.geom_conaffinity[geom])}",
        )
    return table
