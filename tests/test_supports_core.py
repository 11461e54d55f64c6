"""The supports' giving way in the compiled core (`wbcspec._core.level_directions`) against its
numpy reference (`SupportSplit._level_directions`).

The directions Q_k of a level are unique only up to a rotation within the level; what the giving
way uses of them is their span (the projector Q_kᵀ Q_k: the QP's cost ‖y_k‖² and the force
A W Q_kᵀ y_k it chooses do not see the rotation) and the force map's Gram F_k F_kᵀ, F_k = A W Q_kᵀ.
Both are compared to 1e-9, with the ranks, on random stacks (rank-deficient levels, levels inside
the span of those above, levels with more rows than free directions, nearly dependent rows), and
the split's torques and wrenches on pushed states where levels give way.
"""

from __future__ import annotations

import numpy as np
import pytest

from wbcspec import core
from wbcspec.bounds import BoundSettings
from wbcspec.control.soles import polygon_margin, support_polygon
from wbcspec.control.supports import SupportSplit
from wbcspec.controller import ControllerSettings, Level, PrioritizedController
from wbcspec.state import RobotState

TOLERANCE = 1e-9

pytestmark = pytest.mark.skipif(core.compiled is None, reason="the compiled core is not built")


def random_stack(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray, list]:
    """(A, W = L⁻ᵀ, level Jacobians) with every kind of level the giving way meets."""
    basis, _ = np.linalg.qr(rng.standard_normal((n, n)))
    mass = (basis * np.logspace(-2, 2, n)) @ basis.T
    whitening = np.linalg.inv(np.linalg.cholesky(mass)).T
    jacobians: list[np.ndarray | None] = []
    for _ in range(rng.integers(2, 7)):
        kind = rng.integers(6)
        rows = int(rng.integers(1, n + 4))
        if kind == 0:
            jacobians.append(None)
            continue
        jacobian = rng.standard_normal((rows, n)) * rng.uniform(0.1, 10.0, (rows, 1))
        earlier = [block for block in jacobians if block is not None]
        if kind == 1 and rows > 1:  # rank-deficient: a row repeats a combination of the others
            jacobian[-1] = rng.standard_normal(rows - 1) @ jacobian[:-1]
        elif kind == 2 and earlier:  # inside the span of the levels above
            above = np.vstack(earlier)
            jacobian = rng.standard_normal((rows, len(above))) @ above
        elif kind == 3 and earlier:  # nearly so: a direction of its own 1e-3 of its size
            above = np.vstack(earlier)
            jacobian = rng.standard_normal((rows, len(above))) @ above + 1e-3 * jacobian
        jacobians.append(jacobian)
    return mass, whitening, jacobians


def rank_is_clear(whitening: np.ndarray, jacobians: list) -> bool:
    """Whether every level's projected rows have no singular value within a factor 100 of the
    rank tolerance (1e-6 of the rows' norm), where keeping or dropping a direction is a
    rounding-level call in either implementation."""
    taken = np.zeros((0, whitening.shape[0]))
    for jacobian in jacobians:
        if jacobian is None:
            continue
        rows = jacobian @ whitening
        scale = np.linalg.norm(rows)
        rows = rows - (rows @ taken.T) @ taken
        _, singular, vectors = np.linalg.svd(rows, full_matrices=False)
        ratio = singular / (1e-6 * scale)
        if np.any((ratio > 1e-2) & (ratio < 1e2)):
            return False
        taken = np.vstack((taken, vectors[ratio > 1.0]))
    return True


@pytest.mark.parametrize("seed", range(400))
def test_the_compiled_directions_span_what_numpy_spans(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = int(rng.choice([12, 29, 35]))
    mass, whitening, jacobians = random_stack(rng, n)
    while not rank_is_clear(whitening, jacobians):
        mass, whitening, jacobians = random_stack(rng, n)
    state = type("State", (), {"whitening": whitening, "mass_matrix": mass})()
    reference = SupportSplit._level_directions(state, jacobians)
    rows, maps = core.compiled.level_directions(  # type: ignore[union-attr]
        whitening, mass @ whitening, [np.zeros((0, n)) if j is None else j for j in jacobians]
    )
    taken = np.zeros((0, n))
    for index, want in enumerate(reference[1:], start=1):
        got = rows[index]
        if want is None:
            assert len(got) == 0, (index, got.shape)
            continue
        assert got.shape == want.shape, (index, got.shape, want.shape)
        np.testing.assert_allclose(got @ got.T, np.eye(len(got)), atol=TOLERANCE)
        np.testing.assert_allclose(got.T @ got, want.T @ want, atol=TOLERANCE)
        if len(taken):
            assert np.abs(got @ taken.T).max() <= TOLERANCE, index
        taken = np.vstack((taken, got))
        force_map = mass @ (whitening @ want.T)
        scale = float(np.abs(force_map @ force_map.T).max())
        np.testing.assert_allclose(
            maps[index] @ maps[index].T, force_map @ force_map.T, atol=TOLERANCE * scale
        )


def test_the_split_gives_the_same_torques_and_wrenches_with_either_directions(
    humanoid_floating, helpers
):
    """On pushed states where levels give way, the split with the compiled directions and with
    numpy's gives the same torques, wrenches and given-way flags (to 1e-9 of their scale)."""
    robot = humanoid_floating
    rng = np.random.default_rng(5)
    checked = 0
    for _ in range(8):
        q, v = helpers.near_keyframe(robot, rng, speed=1.2)
        outputs = []
        for compiled_directions in (True, False):
            feet = helpers.feet(robot)
            levels: list[Level] = helpers.hands_com_posture_levels(robot)
            controller = PrioritizedController(
                robot,
                levels,
                supports=feet,
                settings=ControllerSettings(bounds=BoundSettings(enforce=False)),
            )
            split = controller._support_split
            assert split._compiled_directions is not None
            if not compiled_directions:
                split._compiled_directions = None
            state = RobotState(robot)
            state.update(q, v, 0.0)
            outputs.append(controller.compute(state))
        compiled_output, numpy_output = outputs
        given_way = numpy_output.supports.given_way
        np.testing.assert_array_equal(compiled_output.supports.given_way, given_way)
        scale = float(np.abs(numpy_output.commanded).max())
        np.testing.assert_allclose(
            compiled_output.commanded, numpy_output.commanded, atol=TOLERANCE * scale
        )
        wrenches = numpy_output.supports.wrenches
        np.testing.assert_allclose(
            compiled_output.supports.wrenches,
            wrenches,
            atol=TOLERANCE * float(np.abs(wrenches).max()),
        )
        checked += given_way is not None and bool(given_way.any())
    assert checked >= 3, checked


@pytest.mark.parametrize("seed", range(10))
def test_the_compiled_support_margin_is_the_polygons(seed: int) -> None:
    """`wbcspec._core.support_margin` against `polygon_margin(support_polygon(...))` on random
    footprints: two rotated soles apart, side by side (collinear heels and toes, the hull's
    slivers), overlapping, or a few scattered points; the point inside or out. A footprint with
    no area (collinear points) is NaN in the core, an error in the reference."""
    rng = np.random.default_rng(seed)
    for _ in range(50):
        kind = rng.integers(4)
        if kind == 3:
            corners = rng.uniform(-0.3, 0.3, (int(rng.integers(3, 9)), 3))
        else:
            soles = []
            for side in (-1.0, 1.0):
                angle = 0.0 if kind == 0 else rng.uniform(-0.5, 0.5)
                rotation = np.array(
                    [[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]]
                )
                local = np.array([[-0.1, -0.05], [0.15, -0.05], [0.15, 0.05], [-0.1, 0.05]])
                offset = [0.0, side * (0.08 if kind == 2 else 0.12)]
                soles.append(local @ rotation.T + offset)
            corners = np.column_stack((np.vstack(soles), np.zeros(8)))
        point = rng.uniform(-0.4, 0.4, 3)
        margin = core.compiled.support_margin(corners, point)
        expected = polygon_margin(support_polygon(corners), point)
        assert abs(margin - expected) <= 1e-12, (margin, expected)
    line = np.array([[0.0, 0.0, 0.0], [0.1, 0.1, 0.0], [0.2, 0.2, 0.0]])
    assert np.isnan(core.compiled.support_margin(line, np.zeros(3)))
    with pytest.raises(ValueError, match="no area"):
        support_polygon(line)
