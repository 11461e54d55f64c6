"""`weighted_qp`: every behavior in one weighted least-squares QP per tick
(`wbcspec.control.qp`)."""

from __future__ import annotations

import eigenpy
import numpy as np

from wbcspec.control.qp.base import (
    Point,
    QPControllerBase,
    level_rank,
)
from wbcspec.controller import (
    ControlOutput,
    LevelDiagnostics,
)
from wbcspec.controller_names import ControllerName
from wbcspec.state import RobotState
from wbcspec.tasks import TaskEvaluation


class WeightedQPController(QPControllerBase):
    """`weighted_qp`: one weighted least-squares QP per tick (see the module's notes)."""

    controller: ControllerName = "weighted_qp"

    def compute(self, state: RobotState) -> ControlOutput:
        evaluations: dict[str, TaskEvaluation] = {}
        problem = self._problem(state, evaluations)
        basis = problem.free
        steps = state.nv if basis is None else basis.shape[1]
        nf = 0 if problem.internal is None else problem.internal.shape[1]
        start = problem.start_acceleration
        ratio = self.qp_settings.level_weight_ratio
        # ε below the least level weight, so that it never outweighs a behavior.
        epsilon = self.qp_settings.regularization * ratio ** (1 - max(len(self.levels), 1))
        # Σ w ‖M y − r‖² + ε ‖y − y_free‖², as stacked rows √w M and √w r.
        stacked, targets, level_rows = [], [], []
        for index, level in enumerate(self.levels):
            rows = self._rows(level, state, evaluations)
            if rows is None:
                level_rows.append(None)
                continue
            scale = rows.scale * ratio ** (-0.5 * index)
            projected = rows.jacobian if basis is None else rows.jacobian @ basis
            residual = rows.command - rows.drift - rows.jacobian @ start
            stacked.append(scale[:, None] * projected)
            targets.append(scale * residual)
            level_rows.append((rows, projected))
        free_target = -self.settings.null_space_damping * state.v - start
        free_target = free_target if basis is None else basis.T @ free_target
        hessian = np.zeros((steps + nf, steps + nf))
        gradient = np.zeros(steps + nf)
        if stacked:
            matrix = np.vstack(stacked)
            target = np.concatenate(targets)
            hessian[:steps, :steps] = matrix.T @ matrix
            gradient[:steps] = -(matrix.T @ target)
        hessian[:steps, :steps] += epsilon * np.eye(steps)
        gradient[:steps] -= epsilon * free_target
        if nf:
            hessian[steps:, steps:] = self.qp_settings.force_regularization * np.eye(nf)
        point = Point(start, np.zeros(nf))
        step, internal, active = self._solve(
            "weighted", state, problem, point, basis, hessian, gradient
        )
        acceleration = start + (step if basis is None else basis @ step)
        point = Point(acceleration, internal)
        diagnostics = self._support_diagnostics(state, problem)
        # A level's torque: its share of the unconstrained optimum, which is linear in the
        # levels' targets (the bounds do not split by level).
        factor = eigenpy.LLT(hessian[:steps, :steps])
        acceleration_map = self._identity_or(basis, state.nv)
        for index, (level, entry) in enumerate(zip(self.levels, level_rows, strict=True)):
            if entry is None:
                diagnostics.append(
                    LevelDiagnostics(level.priority, 0, 0, 0, 0.0, np.zeros(state.nv))
                )
                continue
            rows, projected = entry
            dim = len(rows.command)
            scale = rows.scale * ratio ** (-0.5 * index)
            residual = rows.command - rows.drift - rows.jacobian @ start
            share = factor.solve(projected.T @ (scale**2 * residual))
            torque = state.mass_matrix @ (acceleration_map @ share)
            rank, smallest = level_rank(projected, rows, self.rank_midpoint)
            diagnostics.append(
                LevelDiagnostics(level.priority, dim, rank, dim - rank, smallest, torque)
            )
        return self._output(state, problem, point, diagnostics, evaluations, active)
