"""`hierarchical_qp`: one QP per level, each keeping what the levels above reached
(`wbcspec.control.qp`)."""

from __future__ import annotations

import numpy as np

from wbcspec.control.qp.base import (
    Point,
    Problem,
    QPControllerBase,
    row_normalization,
)
from wbcspec.controller import (
    ControlOutput,
    LevelDiagnostics,
)
from wbcspec.controller_names import ControllerName
from wbcspec.state import RobotState
from wbcspec.tasks import TaskEvaluation


class HierarchicalQPController(QPControllerBase):
    """`hierarchical_qp`: one QP per level, each keeping the levels above (see the module)."""

    controller: ControllerName = "hierarchical_qp"

    def compute(self, state: RobotState) -> ControlOutput:
        evaluations: dict[str, TaskEvaluation] = {}
        problem = self._problem(state, evaluations)
        n = state.nv
        basis = problem.free if problem.free is not None else np.eye(n)
        nf = 0 if problem.internal is None else problem.internal.shape[1]
        point = Point(problem.start_acceleration, np.zeros(nf))
        floor_squared = self.settings.singular_floor**2
        cut = self.rank_midpoint
        stillness = self.qp_settings.stillness
        force_weight = self.qp_settings.force_regularization
        diagnostics = self._support_diagnostics(state, problem)
        active = False
        previous = self._torque(state, problem, point)
        # Whether the point is a solution of the bounds (the supports' least-norm start is not).
        solved = False
        for index, level in enumerate(self.levels):
            rows = self._rows(level, state, evaluations) if basis.shape[1] else None
            if rows is None:
                dim = 0 if basis.shape[1] else sum(t.dim for t in level.tasks)
                diagnostics.append(LevelDiagnostics(level.priority, dim, 0, dim, 0.0, np.zeros(n)))
                continue
            normalization = row_normalization(rows)
            scale = rows.scale * normalization
            matrix = scale[:, None] * (rows.jacobian @ basis)
            residual = scale * (rows.command - rows.drift - rows.jacobian @ point.acceleration)
            steps = basis.shape[1]
            _, singular, right_t = np.linalg.svd(matrix, full_matrices=True)
            curvature = np.full(steps, stillness)
            curvature[: len(singular)] = np.maximum(singular**2, floor_squared)
            # A level whose rows do not see a direction at all leaves it still.
            seen = np.zeros(steps, dtype=bool)
            seen[: len(singular)] = singular > 1e-12
            curvature[~seen] = stillness
            hessian = np.zeros((steps + nf, steps + nf))
            hessian[:steps, :steps] = (right_t.T * curvature) @ right_t
            gradient = np.zeros(steps + nf)
            gradient[:steps] = -(matrix.T @ residual)
            if nf:
                hessian[steps:, steps:] = force_weight * np.eye(nf)
                gradient[steps:] = force_weight * point.internal_force
            step, internal, level_active = self._solve(
                ("level", index), state, problem, point, basis, hessian, gradient, solved
            )
            solved = True
            active |= level_active
            point = Point(point.acceleration + basis @ step, point.internal_force + internal)
            kept = int(np.count_nonzero(singular >= cut))
            dim = len(rows.command)
            torque = self._torque(state, problem, point)
            smallest = float(singular[min(dim, steps) - 1]) if min(dim, steps) else 0.0
            diagnostics.append(
                LevelDiagnostics(level.priority, dim, kept, dim - kept, smallest, torque - previous)
            )
            previous = torque
            # The level keeps its residual: its controlled directions leave the free space.
            basis = basis @ right_t[kept:].T
        if basis.shape[1]:
            # What no level controls: towards v̇ = −K_d v, Euclidean in v̇.
            steps = basis.shape[1]
            target = -self.settings.null_space_damping * state.v - point.acceleration
            hessian = np.zeros((steps + nf, steps + nf))
            hessian[:steps, :steps] = np.eye(steps)
            gradient = np.zeros(steps + nf)
            gradient[:steps] = -(basis.T @ target)
            if nf:
                hessian[steps:, steps:] = force_weight * np.eye(nf)
                gradient[steps:] = force_weight * point.internal_force
            step, internal, free_active = self._solve(
                "free", state, problem, point, basis, hessian, gradient, solved
            )
            active |= free_active
            point = Point(point.acceleration + basis @ step, point.internal_force + internal)
        return self._output(state, problem, point, diagnostics, evaluations, active)

    def _torque(self, state: RobotState, problem: Problem, point: Point) -> np.ndarray:
        wrench = None
        if problem.force_map is not None:
            wrench = self._wrench(problem, point.acceleration, point.internal_force)
        torque = self._generalized_force(state, problem, point.acceleration, wrench)
        torque[self._base] = 0.0
        return torque
