"""The controller's numeric core: the compiled kernels (`wbcspec._core`, C++ with Eigen) and their
numpy reference.

Each kernel is one numeric body of a tick, arrays in and arrays out, with the same signature and
results in both implementations (`tests/test_core.py` compares them on random inputs, and the
controller's torques with either core on random stacks and the shipped files):

* `whiten` — a square root W of A⁻¹ (W Wᵀ = A⁻¹) and A W. The compiled core takes W = L⁻ᵀ from
  the Cholesky factor L of A, so that A W = L comes free; the numpy reference keeps Pinocchio's
  A⁻¹ and its Cholesky factor (`wbcspec.state`). Any square root gives the same torques: the
  formulation depends on W only through W Wᵀ (orthogonal changes of whitened coordinates leave
  every projection, singular value and force unchanged).
* `exact_leading_levels` — the leading levels controlled exactly, solved together from the
  Cholesky factor of their stacked normalized Gram matrix (`wbcspec.controller`'s notes).
* `descend_level` — one level of the level-by-level descent: the normalized rows B̂ = Ŝ J W Z,
  the shortcut of a level that takes every free direction (one Cholesky factorization), else the
  symmetric eigendecomposition of B̂ B̂ᵀ with its C² rank blend, the singular floor, the kept
  directions' force and the update Z ← Z (I − V diag(s) Vᵀ).
* `least_norm_wrench` — the supports' least weighted-norm wrench (`wbcspec.supports`).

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


def symmetric_eigen(matrix: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues (ascending) and orthonormal eigenvectors of a symmetric matrix (Eigen's
    self-adjoint solver through eigenpy: at 3-40 rows a fraction of `numpy.linalg.eigh`)."""
    solver = eigenpy.SelfAdjointEigenSolver(matrix)
    return solver.eigenvalues(), solver.eigenvectors()


def symmetric_eigenvalues(matrix: np.ndarray) -> np.ndarray:
    """Eigenvalues (ascending) of a symmetric matrix, without its eigenvectors."""
    options = eigenpy.DecompositionOptions.EigenvaluesOnly
    return eigenpy.SelfAdjointEigenSolver(matrix, options).eigenvalues()


def rank_blend_eigenvalues(eigenvalues: np.ndarray, high: float) -> np.ndarray:
    """Controlled fraction of each direction from λ = σ²: 1 at λ ≥ high, 0 at λ ≤ high / 100.

    A C² smoothstep in log₁₀ σ over one decade of σ below √high, so the controlled fraction,
    and with it the torque, change continuously as a direction becomes (un)controllable.
    """
    u = 1.0 + 0.5 * np.log10(np.maximum(eigenvalues, 1e-300) / high)
    u = np.clip(u, 0.0, 1.0)
    return u**3 * (10.0 - 15.0 * u + 6.0 * u**2)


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


def _kept_directions(
    eigenvalues: np.ndarray, eigenvectors: np.ndarray, activation: np.ndarray, band: Band
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray] | None:
    """The directions above the band's low end: (λ, eigenvectors, controlled fractions c or None
    when all are fully controlled, c / max(λ, floor)); None when none is kept."""
    first = 0 if eigenvalues[0] > band.low else int(np.searchsorted(eigenvalues, band.low, "right"))
    if first == len(eigenvalues):
        return None
    kept, vectors = eigenvalues[first:], eigenvectors[:, first:]
    full_rank = kept[0] >= band.high
    controlled: np.ndarray | None
    if not len(activation):
        controlled = None if full_rank else rank_blend_eigenvalues(kept, band.high)
    else:
        involvement = (vectors * vectors).T @ activation
        controlled = (
            involvement if full_rank else rank_blend_eigenvalues(kept, band.high) * involvement
        )
    if controlled is None and kept[0] >= band.floor:
        return kept, vectors, None, 1.0 / kept
    inverse = 1.0 / np.maximum(kept, band.floor)
    return kept, vectors, controlled, inverse if controlled is None else controlled * inverse


def _eq28_force(
    scaled: np.ndarray,
    projected: np.ndarray,
    whitened: np.ndarray,
    scale: np.ndarray,
    command: np.ndarray,
    drift: np.ndarray,
    activation: np.ndarray,
    bias_whitened: np.ndarray,
    band: Band,
) -> np.ndarray:
    """Eq. (28): Γ = J_{k|<k}ᵀ (Λ_k F*_k + μ_k + p_k) with the level's own inertia: in whitened
    coordinates B̂ᵀ (Ĵ Ĵᵀ)⁺ Ŝ (F* + J̃ h̃ − J̇ v), Ĵ the unprojected scaled rows."""
    kept = _kept_directions(*symmetric_eigen(scaled @ scaled.T), activation, band)
    if kept is None:
        return np.zeros(projected.shape[1])
    _, vectors, _, inverse = kept
    own = scale * (command + whitened @ bias_whitened - drift)
    return projected.T @ (vectors @ (inverse * (vectors.T @ own)))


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
    ) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:
        """The leading levels controlled exactly (levels [level_bounds[k], level_bounds[k + 1])
        of the stacked rows), by Gram-Schmidt from one Cholesky factor L of B̂ B̂ᵀ.

        Returns:
            (levels done, their whitened forces n x done, Z = I − Qᵀ Q, each level's smallest
            normalized singular value); (0, …) when the first level is not exact.
        """
        nothing = (0, _EMPTY_MATRIX, _EMPTY_MATRIX, np.zeros(0))
        whitened = jacobian @ whitening
        scale = row_scale(whitened, segment_bounds, segment_factors)
        normalized = scale[:, None] * whitened
        gram = normalized @ normalized.T
        levels = len(level_bounds) - 1
        factor = eigenpy.LLT(gram)
        # A singular level (a duplicate behavior, a zero weight) fails the whole factorization;
        # the levels above it may still be exact: the leading block of a Cholesky factor is the
        # leading block's factor.
        while factor.info() != eigenpy.ComputationInfo.Success and levels > 1:
            levels -= 1
            rows = level_bounds[levels]
            factor = eigenpy.LLT(gram[:rows, :rows])
        if factor.info() != eigenpy.ComputationInfo.Success:
            return nothing
        lower = factor.matrixL()
        smallest = []
        for level in range(levels):
            begin, end = level_bounds[level], level_bounds[level + 1]
            block = lower[begin:end, begin:end]
            eigenvalues = symmetric_eigenvalues(block @ block.T)
            if eigenvalues[0] < exact_eigenvalue:
                break
            smallest.append(math.sqrt(eigenvalues[0]))
        done = len(smallest)
        if done == 0:
            return nothing
        rows = level_bounds[done]
        if done < levels:
            lower = lower[:rows, :rows]
            factor = eigenpy.LLT(gram[:rows, :rows])
        # L⁻¹ = (L⁻ᵀ)ᵀ, and L⁻ᵀ = (L Lᵀ)⁻¹ L.
        inverse_lower = factor.solve(lower).T
        directions = inverse_lower @ normalized[:rows]
        target = scale[:rows] * (command[:rows] + whitened[:rows] @ bias_whitened - drift[:rows])
        # Column i: the force along direction i; the levels' forces sum their own directions.
        contributions = directions.T * (inverse_lower @ target)
        forces = np.add.reduceat(contributions, level_bounds[:done], axis=1)
        free = np.eye(len(whitening)) - directions.T @ directions
        return done, forces, free, np.array(smallest)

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
        """One level of the descent.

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
        dim = len(command)
        identity = not free.size
        whitened = jacobian @ whitening
        scale = row_scale(whitened, segment_bounds, segment_factors)
        scaled = scale[:, None] * whitened
        projected = scaled if identity else scaled @ free
        target = np.zeros(0)
        if compensated:
            # The acceleration the levels above and the bias already produce in this level, and
            # Ŝ (F* − ẍ⁻), what is left for the level to add.
            induced = whitened @ (whitened_force - bias_whitened) + drift
            target = scale * (command - induced)

        def eq28() -> np.ndarray:
            return _eq28_force(
                scaled, projected, whitened, scale, command, drift, activation, bias_whitened, band
            )

        if free_rank >= 0 and dim > free_rank and not len(activation):
            # With Z the orthogonal projector onto the free space, every singular value of B̂ on
            # range(Z) exceeds √λ_e exactly when B̂ᵀ B̂ + (I − Z) − λ_e I is positive definite;
            # the least-norm solution is then (B̂ᵀ B̂ + (I − Z))⁻¹ B̂ᵀ r.
            normal = projected.T @ projected
            n = len(normal)
            exact_identity = band.exact * np.eye(n)
            shifted = (
                normal - exact_identity
                if identity
                else normal + ((np.eye(n) - exact_identity) - free)
            )
            if eigenpy.LLT(shifted).info() == eigenpy.ComputationInfo.Success:
                factor = eigenpy.LLT(shifted + exact_identity)
                force = factor.solve(projected.T @ target) if compensated else eq28()
                return 1, force, _EMPTY_MATRIX, 0, free_rank, dim - free_rank, 0.0
        eigenvalues, eigenvectors = symmetric_eigen(projected @ projected.T)
        values = eigenvalues.tolist()
        at_or_below_low = int(np.count_nonzero(eigenvalues <= band.low))
        dropped = int(np.count_nonzero(eigenvalues < band.midpoint))
        smallest = math.sqrt(max(values[0], 0.0)) if dim else 0.0
        kept = _kept_directions(eigenvalues, eigenvectors, activation, band)
        if kept is None:
            n = projected.shape[1]
            return (
                0,
                np.zeros(n),
                _EMPTY_MATRIX,
                free_rank,
                dim - at_or_below_low,
                dropped,
                smallest,
            )
        eigenvalues_kept, vectors, controlled, inverse = kept
        rank = (
            dim - at_or_below_low
            if controlled is None
            else int(np.count_nonzero(controlled >= 0.5))
        )
        # Orthonormal directions of the level in the free space: B̂ᵀ u_i / σ_i.
        sigma = np.sqrt(eigenvalues_kept)
        basis = projected.T @ (vectors / sigma)
        # Along each direction: c_i σ_i / max(σ_i², floor²) times its residual.
        force = basis @ ((sigma * inverse) * (vectors.T @ target)) if compensated else eq28()
        # An orthogonal projector Z leaves the directions it spans unchanged (Z B̂ᵀ = B̂ᵀ); a Z
        # that a level before has controlled in part does not.
        projector = identity or free_rank >= 0
        if not projector:
            force = free @ force
        # The directions this level controls leave the free space, as far as it controls them:
        # Z ← Z (I − V diag(s) Vᵀ), s = 1 − √(1 − c).
        if controlled is None:
            taken = basis
            if free_rank >= 0:
                free_rank -= len(sigma)
        else:
            taken = basis * (1.0 - np.sqrt(np.maximum(1.0 - controlled, 0.0)))
            free_rank = -1
        if not projector:
            taken = free @ taken
        new_free = (np.eye(len(basis)) if identity else free) - taken @ basis.T
        return 2, force, new_free, free_rank, rank, dropped, smallest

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
