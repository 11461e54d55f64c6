"""The controller's numeric core: the compiled kernels (`wbcspec._core`, C++ with Eigen) and their
numpy reference.

Each kernel is one numeric body of a tick, arrays in and arrays out, with the same signature and
results in both implementations. The numpy ones (`NumpyKernels`) compose the steps of
`wbcspec.control.kernels`, the controller's own numpy code, as `wbcspec.control.descent`
composes them, so that the compiled core is compared with the reference itself
(`tests/test_core.py`: kernel by kernel on random inputs, and the controller's torques with
either core on random stacks and the shipped files):

* `whiten` — W = L⁻ᵀ from the Cholesky factor L of A: W Wᵀ = A⁻¹, and A W = L comes free. (Any
  square root of A⁻¹ gives the same torques: the formulation depends on W only through W Wᵀ.)
* `exact_leading_levels` — the leading levels controlled exactly, solved together from the
  Cholesky factor of their stacked normalized Gram matrix.
* `descend_level` — one level of the level-by-level descent: the normalized rows B̂ = Ŝ J W Z,
  the shortcut of a level that takes every free direction (one Cholesky factorization), else the
  symmetric eigendecomposition of B̂ B̂ᵀ with its C² rank blend, the singular floor, the kept
  directions' force (eq. 19, or eq. 28 with the level's own inertia) and the update
  Z ← Z (I − V diag(s) Vᵀ). `wbcspec.control.kernels` gives the derivation.
* `DescentStack` — the whole descent of a tick (`wbcspec.control.descent`): the levels'
  stacking under the blend decisions, the blends' branches and their interpolation, the
  leading exact levels and every level's step, from each level's candidate rows; its reference
  is the numpy `Hierarchy.descend`, which composes the kernels above (`tests/test_core.py`
  compares the torques, also on blending stacks).
* `least_norm_wrench` — the supports' least weighted-norm wrench (`wbcspec.control.supports`).
* `support_margin` — the capture point's margin in the support polygon (its reference
  `polygon_margin(support_polygon(...))` in `wbcspec.control.soles`).
* `level_directions` — the levels' giving-way directions and force maps of the supports' split;
  its reference is `SupportSplit._level_directions` in `wbcspec.control.supports`
  (`tests/test_supports_core.py`), called there, not through `kernels`.

Conventions shared by both: a behavior's rows are a segment [bounds[s], bounds[s + 1]) with a
factor √w_s / max √w of its level (0: the behavior does not act), and its row scale is that
factor over the RMS of its whitened row norms; Z of size 0 stands for the identity (no level
above), ``free_rank`` −1 for a Z that is no longer an orthogonal projector, an ``activation`` of
size 0 for every row fully active.

`ControllerSettings.core` picks the implementation. Its default is the environment variable
``WBCSPEC_CORE`` (``compiled`` or ``numpy``, for every command: ``WBCSPEC_CORE=numpy wbc run
FILE`` runs the reference), else the compiled core whenever the extension imports
(`COMPILED_ERROR` says why it did not); `CORE_ERROR` says what is wrong with the variable.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from types import ModuleType
from typing import Literal, Protocol

import eigenpy
import numpy as np

CoreName = Literal["compiled", "numpy"]
CORES: tuple[CoreName, ...] = ("compiled", "numpy")

compiled: ModuleType | None
try:
    from wbcspec import _core as compiled  # type: ignore[attr-defined]

    COMPILED_ERROR = ""
except ImportError as error:  # a checkout without a build: `make core`
    compiled = None
    COMPILED_ERROR = str(error)


def _default_core() -> tuple[CoreName, str]:
    """The default core and, when ``WBCSPEC_CORE`` asks for one it cannot be, why."""
    built: CoreName = "compiled" if compiled is not None else "numpy"
    asked = os.environ.get("WBCSPEC_CORE", "")
    if not asked:
        return built, ""
    if asked == "numpy":
        return "numpy", ""
    if asked == "compiled":
        if compiled is None:
            return (
                built,
                f"WBCSPEC_CORE=compiled: the compiled core is not built ({COMPILED_ERROR})",
            )
        return "compiled", ""
    return built, f"WBCSPEC_CORE: unknown core '{asked}' (valid: {', '.join(CORES)})"


DEFAULT_CORE, CORE_ERROR = _default_core()

_EMPTY_MATRIX = np.zeros((0, 0))
_EMPTY_MATRIX.setflags(write=False)


@dataclass(frozen=True, slots=True)
class Band:
    """The rank decisions' constants, on eigenvalues λ = σ² of a normalized Gram matrix.

    Attributes:
        low: at or below it a direction is dropped (rank_threshold²).
        high: at or above it a direction is fully controlled ((10 rank_threshold)²).
        midpoint: where the rank blend is one half (10 rank_threshold²).
        floor: a kept direction's λ is floored at it in the inverse (singular_floor²).
        exact: max(floor, high): at and above it a direction is controlled exactly.
    """

    low: float
    high: float
    midpoint: float
    floor: float
    exact: float


class Kernels(Protocol):
    """The kernels' signatures, as `wbcspec._core` and `NumpyKernels` both provide them."""

    Band: type

    def whiten(self, mass_matrix: np.ndarray) -> tuple[bool, np.ndarray, np.ndarray]: ...

    def exact_leading_levels(
        self,
        jacobian: np.ndarray,
        whitening: np.ndarray,
        bias_whitened: np.ndarray,
        command: np.ndarray,
        drift: np.ndarray,
        segment_bounds: list[int],
        segment_factors: list[float],
        level_bounds: list[int],
        exact_eigenvalue: float,
        free: np.ndarray,
        whitened_force: np.ndarray,
    ) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]: ...

    def descend_level(
        self,
        jacobian: np.ndarray,
        whitening: np.ndarray,
        command: np.ndarray,
        drift: np.ndarray,
        activation: np.ndarray,
        segment_bounds: list[int],
        segment_factors: list[float],
        whitened_force: np.ndarray,
        bias_whitened: np.ndarray,
        free: np.ndarray,
        free_rank: int,
        compensated: bool,
        band,
    ) -> tuple[int, np.ndarray, np.ndarray, int, int, int, float]: ...

    def least_norm_wrench(
        self, base_columns: np.ndarray, metric: np.ndarray, base_force: np.ndarray
    ) -> tuple[bool, np.ndarray]: ...

    def joint_acceleration_bounds(
        self,
        q: np.ndarray,
        v: np.ndarray,
        mass_matrix: np.ndarray,
        bias: np.ndarray,
        q_indices: np.ndarray,
        v_indices: np.ndarray,
        lower_position: np.ndarray,
        upper_position: np.ndarray,
        max_speed: np.ndarray,
        torque_limits: np.ndarray,
        period: float,
        braking_fraction: float,
        max_braking: float,
    ) -> tuple[np.ndarray, np.ndarray]: ...

    def breaks_bounds(
        self,
        commanded: np.ndarray,
        limits: np.ndarray,
        whitening: np.ndarray,
        v_indices: np.ndarray,
        whitened_total: np.ndarray,
        bias_whitened: np.ndarray,
        lower: np.ndarray,
        upper: np.ndarray,
    ) -> bool: ...


def row_scale(whitened: np.ndarray, bounds: list[int], factors: list[float]) -> np.ndarray:
    """S per row: per behavior its factor (√w / the level's largest √w) over the RMS of its
    whitened row norms, the inverse square root of its mean effective mass [1/√kg or so]; 0 for
    a behavior of zero factor or of (numerically) zero rows."""
    scale = np.zeros(len(whitened))
    for index, factor in enumerate(factors):
        start, stop = bounds[index], bounds[index + 1]
        block = whitened[start:stop]
        mean = float(np.vdot(block, block)) / (stop - start)
        if factor > 0.0 and mean > 1e-24:
            scale[start:stop] = factor / math.sqrt(mean)
    return scale


class NumpyKernels:
    """The numpy reference of `wbcspec._core`, function for function."""

    Band = Band

    @staticmethod
    def whiten(mass_matrix: np.ndarray) -> tuple[bool, np.ndarray, np.ndarray]:
        """(success, W, A W) with W = L⁻ᵀ, L the Cholesky factor of A."""
        factor = eigenpy.LLT(mass_matrix)
        if factor.info() != eigenpy.ComputationInfo.Success:
            return False, _EMPTY_MATRIX, _EMPTY_MATRIX
        lower = factor.matrixL()
        # (L Lᵀ)⁻¹ L = L⁻ᵀ.
        return True, factor.solve(lower), lower

    @staticmethod
    def exact_leading_levels(
        jacobian: np.ndarray,
        whitening: np.ndarray,
        bias_whitened: np.ndarray,
        command: np.ndarray,
        drift: np.ndarray,
        segment_bounds: list[int],
        segment_factors: list[float],
        level_bounds: list[int],
        exact_eigenvalue: float,
        free: np.ndarray,
        whitened_force: np.ndarray,
    ) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:
        """The leading levels controlled exactly (levels [level_bounds[k], level_bounds[k + 1])
        of the stacked rows), by `wbcspec.control.kernels.exact_leading_levels`, below levels
        that left the orthogonal projector `free` (size 0: Z = I) and the force
        `whitened_force` (size 0: none).

        Returns:
            (levels done, their whitened forces n x done, Z − Qᵀ Q, each level's smallest
            normalized singular value); (0, …) when the first level is not exact.
        """
        from wbcspec.control import kernels as steps  # which imports this module's users

        whitened = jacobian @ whitening
        scale = row_scale(whitened, segment_bounds, segment_factors)
        above = free if free.size else None
        exact = steps.exact_leading_levels(
            whitened,
            scale,
            level_bounds[:-1],
            command,
            drift,
            bias_whitened,
            exact_eigenvalue,
            above,
            whitened_force if whitened_force.size else None,
        )
        if exact is None:
            return 0, _EMPTY_MATRIX, _EMPTY_MATRIX, np.zeros(0)
        left = np.eye(len(whitening)) if above is None else above
        free = left - exact.directions.T @ exact.directions
        return exact.count, exact.forces, free, np.array(exact.smallest)

    @staticmethod
    def descend_level(
        jacobian: np.ndarray,
        whitening: np.ndarray,
        command: np.ndarray,
        drift: np.ndarray,
        activation: np.ndarray,
        segment_bounds: list[int],
        segment_factors: list[float],
        whitened_force: np.ndarray,
        bias_whitened: np.ndarray,
        free: np.ndarray,
        free_rank: int,
        compensated: bool,
        band: Band,
    ) -> tuple[int, np.ndarray, np.ndarray, int, int, int, float]:
        """One level of the descent, from the steps of `wbcspec.control.kernels` composed as
        `wbcspec.control.descent.Hierarchy` composes them.

        Args:
            jacobian, command, drift, activation: the level's acting rows (J, F*, J̇ v, and per
                row its activation, or size 0 for all fully active).
            whitened_force: Wᵀ Γ of the levels above.
            free: Z (size 0: the identity); free_rank: its rank while it is an orthogonal
                projector, else −1.
            compensated: the paper's eq. (19) (the levels above compensated); False: eq. (28).

        Returns:
            (kind, the level's whitened force, the new Z, its rank or −1, rank, dropped,
            smallest normalized singular value); kind 0: no direction kept, Z unchanged (the
            returned Z is empty); 1: the level took all of the free space (Z = 0, rank 0, the
            returned Z empty); 2: Z is the one returned.
        """
        from wbcspec.control import kernels as steps  # which imports this module's users

        dim, n = len(command), len(whitening)
        identity = not free.size
        free_or_none = None if identity else free
        active = activation if len(activation) else None
        rank_band = (band.low, band.high)
        whitened = jacobian @ whitening
        scale = row_scale(whitened, segment_bounds, segment_factors)
        scaled = scale[:, None] * whitened
        projected = scaled if identity else scaled @ free

        def force_of(directions=None, normal=None) -> np.ndarray:
            if not compensated:  # eq. (28), the level's own inertia
                own = scale * (command + whitened @ bias_whitened - drift)
                return steps.own_inertia_force(
                    scaled, projected, own, active, rank_band, band.floor
                )
            # Ŝ (F* − ẍ⁻): what is left for the level once the levels above have acted.
            target = scale * (command - (whitened @ (whitened_force - bias_whitened) + drift))
            if normal is not None:
                return normal.solve(projected.T @ target)
            assert directions is not None
            return steps.directions_force(directions, target)

        if free_rank >= 0 and dim > free_rank and active is None:
            exact_identity = band.exact * np.eye(n)
            normal = steps.fills_free_space(
                projected, free_or_none, exact_identity, np.eye(n) - exact_identity
            )
            if normal is not None:
                force = force_of(normal=normal)
                return 1, force, _EMPTY_MATRIX, 0, free_rank, dim - free_rank, 0.0
        directions = steps.level_directions(projected, active, rank_band, band.floor)
        eigenvalues = directions.eigenvalues
        at_or_below_low = int(np.count_nonzero(eigenvalues <= band.low))
        dropped = int(np.count_nonzero(eigenvalues < band.midpoint))
        smallest = math.sqrt(max(float(eigenvalues[0]), 0.0)) if dim else 0.0
        kept = directions.kept
        if kept is None:
            unchanged = (free_rank, dim - at_or_below_low, dropped, smallest)
            return 0, np.zeros(n), _EMPTY_MATRIX, *unchanged
        controlled = kept.controlled
        rank = dim - at_or_below_low if controlled is None else int(np.sum(controlled >= 0.5))
        force = force_of(directions=directions)
        # An orthogonal projector Z leaves the directions it spans unchanged (Z B̂ᵀ = B̂ᵀ).
        projector = identity or free_rank >= 0
        if not projector:
            force = free @ force
        new_free = steps.remove_directions(free_or_none, np.eye(n), directions, projector)
        if controlled is not None:
            free_rank = -1
        elif free_rank >= 0:
            free_rank -= len(kept.eigenvalues)
        return 2, force, new_free, free_rank, rank, dropped, smallest

    @staticmethod
    def joint_acceleration_bounds(
        q: np.ndarray,
        v: np.ndarray,
        mass_matrix: np.ndarray,
        bias: np.ndarray,
        q_indices: np.ndarray,
        v_indices: np.ndarray,
        lower_position: np.ndarray,
        upper_position: np.ndarray,
        max_speed: np.ndarray,
        torque_limits: np.ndarray,
        period: float,
        braking_fraction: float,
        max_braking: float,
    ) -> tuple[np.ndarray, np.ndarray]:
        """The joints' acceleration bounds (`wbcspec.control.bounds.joint_acceleration_bounds`)."""
        from wbcspec.control.bounds import joint_acceleration_bounds  # which imports this module

        return joint_acceleration_bounds(
            q,
            v,
            mass_matrix,
            bias,
            q_indices,
            v_indices,
            lower_position,
            upper_position,
            max_speed,
            torque_limits,
            period,
            braking_fraction,
            max_braking,
        )

    @staticmethod
    def breaks_bounds(
        commanded: np.ndarray,
        limits: np.ndarray,
        whitening: np.ndarray,
        v_indices: np.ndarray,
        whitened_total: np.ndarray,
        bias_whitened: np.ndarray,
        lower: np.ndarray,
        upper: np.ndarray,
    ) -> bool:
        """Whether the paper's torque leaves a torque limit (beyond 1e-9 of it) or a bounded
        joint's acceleration v̇ = W (ũ − h̃) leaves [lower, upper] (the controller's check)."""
        slack = 1e-9 * limits
        if np.any(commanded > limits + slack) or np.any(commanded < -limits - slack):
            return True
        acceleration = whitening[v_indices] @ (whitened_total - bias_whitened)
        return bool(np.any(acceleration > upper) or np.any(acceleration < lower))

    @staticmethod
    def least_norm_wrench(
        base_columns: np.ndarray, metric: np.ndarray, base_force: np.ndarray
    ) -> tuple[bool, np.ndarray]:
        """f = D (J_bᵀ D)ᵀ (J_bᵀ D² J_b)⁻¹ Γ_b: the least weighted-norm wrenches (D = diag of
        `metric`) that realize the base's generalized force Γ_b through J_b, the supports' base
        columns; (False, …) when the supports do not hold the base (J_b rank deficient)."""
        scaled = base_columns.T * metric
        gram = eigenpy.LLT(scaled @ scaled.T)
        if gram.info() != eigenpy.ComputationInfo.Success:
            return False, np.zeros(0)
        return True, metric * (scaled.T @ gram.solve(base_force))


def kernels(core: CoreName) -> Kernels:
    """The kernels of `core`; a clear error when the compiled ones were asked for and not built."""
    if core == "numpy":
        return NumpyKernels()
    if core == "compiled":
        if compiled is None:
            raise RuntimeError(
                f"the compiled core wbcspec._core is not built ({COMPILED_ERROR}): "
                "`make core` builds it in a checkout, `pip install .` when installing"
            )
        return compiled  # type: ignore[return-value]
    raise ValueError(f"unknown core '{core}' (valid: {', '.join(CORES)})")
