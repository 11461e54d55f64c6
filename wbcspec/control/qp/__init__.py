"""The field's two QP formulations of prioritized whole-body control, beside the paper's.

Both solve, every tick, for the joint accelerations v̇ (n), the actuator torques τ and the
contact wrenches f (per support [force; moment], or a force for a point contact, in world axes
at the support frame) of

    A v̇ + h = Sᵀ τ + J_sᵀ f          (equations of motion; S selects the actuated coordinates)
    J_s v̇ + J̇_s v = F*_s             (the supports; F*_s is the supports' command, zero
                                       acceleration plus the stiffness that holds each sole where
                                       it stood, as for the paper's controller)

under the bounds: |τ_i| ≤ τ_max,i; per support the admissible wrenches of `wbcspec.supports`
(in the sole's axes a friction pyramid inside the cone, a least normal force, the centre of
pressure inside the sole, a bounded yaw moment: the rows G f ≤ g the paper's controller keeps
its own split in); and the joint-acceleration bounds of `wbcspec.bounds.JointBounds`, the
paper's controller's (each limited joint kept inside its range less a margin and below its
speed limit, read as v̇ bounds one control period ahead; hard, made soft only on a tick where
they contradict the others). Behaviors are acceleration tasks, J_k v̇ + J̇_k v = F*_k.

**The equalities are eliminated**, not handed to the solver: the actuated rows of the equations
of motion give τ = (A v̇ + h − J_sᵀ f)_act; the supports leave v̇ = v̇₀ + Z_v y with v̇₀ their
least-norm solution and Z_v an orthonormal basis of null(J_s); the base rows
J_{s,b}ᵀ f = A_b v̇ + h_b leave f = P (A_b v̇ + h_b) + Z_f y_f, P the least-norm solution in the
metric ‖force‖² + ‖moment‖²/ℓ² of the paper's controller and Z_f its internal wrenches. Every QP
is then over (y, y_f) with inequality rows only, and every solution satisfies the equalities
exactly (on a fixed base, v̇₀ = 0, Z_v = I and there is no f).

**`weighted_qp`** (the formulation of TSID and mc_rtc) is one QP:

    min  Σ_k Σ_{b ∈ level k} w_b ‖a_b (J_b v̇ + J̇_b v − F*_b)‖²  +  ε ‖v̇ + K_d v‖²  +  ε_f ‖y_f‖²

with w_b = weight_b · ρ^(−k), k the level's place in priority order (0 for the most important)
and ρ = `QPSettings.level_weight_ratio` (100: weights 1, 10⁻², 10⁻⁴, …), a_b the behavior's
activation per row (a barrier's zone, a schedule's blend), in the behaviors' own units (m/s²,
rad/s²: no normalization, as those tools do). The regularization ε, `regularization` times the
least level weight ρ^(1−L) so that it outweighs no behavior, damps what no behavior uses,
towards the v̇ = −K_d v the paper's controller gives its free space.
Priorities are soft: every behavior gives way to every other by its weight ratio, a level above
is disturbed by a conflicting level below in proportion to ρ^(−1), and nothing is dynamically
consistent; with one behavior and no active bound it is exact inverse dynamics (J v̇ + J̇ v = F*
up to the regularization, a relative 10⁻⁴ / σ² along a direction of singular value σ). The Hessian's conditioning grows as ρ^(L−1) / ε: a file of six levels
spans 10¹⁴, about what double precision and the solver still take.

**`hierarchical_qp`** (Escande, Mansard and Wieber 2014; OpenSoT, the stack of tasks) is one QP
per level, in priority order, over what the levels above leave:

    min_y  ½ ‖S_k (J_k (v̇_<k + Z_k y) + J̇_k v − F*_k)‖²_floored  +  ½ ε_f ‖y_f‖²

with S_k per behavior √weight · activation over the RMS Euclidean norm of its Jacobian's rows
(so that singular values measure geometry, as in the paper's controller, but in the Euclidean
metric of v̇ instead of A⁻¹), and "floored": with M = S_k J_k Z_k = U Σ Vᵀ the Hessian is
V diag(max(σᵢ², floor²)) Vᵀ (`ControllerSettings.singular_floor`; directions M does not see get a
tiny δ that keeps them still), so that without an active bound the level's step is the paper's
floored least-squares inverse V diag(σ / max(σ², floor²)) Uᵀ r. The level then keeps its optimal
residual: the directions with σ at or above the rank midpoint (√10 ·
`ControllerSettings.rank_threshold`) leave the free space, Z_{k+1} = Z_k V_rest, so no level
below can change the accelerations of those directions (to the solver's tolerance). What is left
after the last level is steered, in one more QP, towards v̇ = −K_d v. The hierarchy is strict;
the levels' accelerations are those of the paper's controller wherever both are exact (at the
acceleration level a strict hierarchy of exact levels is dynamically consistent in any metric);
the metric decides only how the leftover freedom is used (Euclidean here, A⁻¹ in the paper's
controller) and how a level trades off behaviors and weak directions. Entering rows (a
barrier's ramp, a schedule's blend) are scaled by their activation and leave the free space
once their scaled singular value crosses the rank midpoint: a hard switch for the levels below,
as in the formulation's own implementations (the paper's controller interpolates whole stacks
instead).

Each QP first tries its unconstrained minimizer (one Cholesky solve): when it keeps every bound
it is the solution. Otherwise the bound rows are projected into the QP's freedom and `daqp` (a
dual active-set solver made for small dense and hierarchical QPs) solves it, warm-started from
the previous tick's multipliers of the same constraint rows (per level for the hierarchy). Each level's bounds are widened where the point found above sits outside them by the
solver's tolerance, so that staying put is always feasible below; a QP infeasible even so (the
bounds contradict the supports) is solved without its inequalities and the torque clipped.
"""

from wbcspec.control.qp.base import AccelerationBounds, QPControllerBase, QPSettings
from wbcspec.control.qp.hierarchical import HierarchicalQPController
from wbcspec.control.qp.weighted import WeightedQPController

# Either QP controller (for annotations).
QPController = QPControllerBase

QP_CONTROLLERS: dict[str, type[QPControllerBase]] = {
    "weighted_qp": WeightedQPController,
    "hierarchical_qp": HierarchicalQPController,
}

__all__ = [
    "QP_CONTROLLERS",
    "AccelerationBounds",
    "HierarchicalQPController",
    "QPController",
    "QPControllerBase",
    "QPSettings",
    "WeightedQPController",
]
