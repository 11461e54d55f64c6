"""The numeric steps of the descent: arrays in, arrays out, no controller state.

Each function here is one step of a level (or of the leading levels together) on plain arrays,
so that a compiled implementation can stand in for it; `wbcspec.control.descent` calls them
through this module's namespace.

**Whitened coordinates.** With a square root W of A⁻¹ (W Wᵀ = A⁻¹) and ũ = Wᵀ Γ, joint
accelerations are v̇ = W (ũ − h̃), h̃ = Wᵀ h, and every A⁻¹-weighted operator of the formulation
becomes Euclidean: J A⁻¹ Jᵀ = J̃ J̃ᵀ with J̃ = J W, the dynamically consistent null-space
projector N becomes the orthogonal projector onto null(J̃), and J_{k|<k}ᵀ = A W Z B_kᵀ with
B_k = J̃_k Z, where Z Zᵀ is the projector onto what the levels above leave free. A level then
solves ``B_k y = F*_k − ẍ⁻_k`` in the least-squares, least-norm sense, ``Γ_k = A W Z y``. This is
exactly eq. (17)-(19) when B_k has full row rank and eqs. (21)-(26) (control along the
eigenvectors of J_{k|<k} A⁻¹ J_{k|<k}ᵀ with non-zero eigenvalues) when it does not.

**Rank decisions** are made on B̂ = S B with each behavior's rows scaled by S = √w / (RMS of
its whitened row norms), the inverse square root of the behavior's mean effective mass, so that
singular values measure geometry (how much of a behavior survives the projection) and not inertia
scale or units; the same scaling sets the weighted least-squares trade-off inside a level
(`row_scale`). Directions whose normalized singular value σ lies below ``rank_threshold`` are
dropped, those above ten times it are kept, with a C² blend in log σ between, so a direction
that becomes uncontrollable fades out without a torque jump. The same blend, multiplied by the
activation of the rows a direction involves (a barrier's rows entering their zone), decides the
fraction c of the direction a level controls and removes from the space left to the levels
below: Z ← Z (I − V diag(s) Vᵀ) with s = 1 − √(1 − c), V the right singular vectors of B̂ (the
level's directions in whitened joint space; `level_directions`, `remove_directions`).

**Nearly singular directions.** A kept direction with a small σ costs a whitened force 1/σ
times its residual: a direction barely above the rank band whose target cannot be reached (a CoM
offset that, once a posture holds most joints, only the wrists and ankles can produce) would
drive light joints at thousands of rad/s² into their position and torque limits. Below
``singular_floor`` a direction is therefore commanded as if its σ were the floor: λ = σ² is
floored at floor² in the inverse, which caps the whitened force per unit residual at 1/floor,
and a fraction σ²/floor² of the direction's command is realized. Directions above the floor, the
working range of a well-posed level, are controlled exactly (ẍ = F*).

**Shortcuts.** Two cases common in practice are computed without a per-level
eigendecomposition, with exactly the torques the level-by-level descent gives
(`tests/test_controller.py` checks both against it): the leading levels that are controlled
exactly (every normalized singular value at or above the floor) are one Gram-Schmidt of their
stacked rows, from one Cholesky factorization (`exact_leading_levels`); and a level that takes
every direction left, such as a posture below them, is one least-squares solve whose Cholesky
factorization also tests that it applies (`fills_free_space`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import eigenpy
import numpy as np

from wbcspec.control.linalg import rank_blend_eigenvalues, symmetric_eigen, symmetric_eigenvalues


def eigenvalue_band(rank_threshold: float) -> tuple[float, float]:
    """(low, high): the rank blend's band on eigenvalues λ = σ² of a level's normalized Gram
    matrix, dropped at σ below ``rank_threshold``, fully controlled above ten times it."""
    return rank_threshold**2, (10.0 * rank_threshold) ** 2


def row_scale(
    whitened_jacobian: np.ndarray,
    sqrt_weight: float | list[float],
    segments: list[tuple[int, int]] | None,
) -> np.ndarray | float:
    """S: per behavior, √weight over the RMS whitened norm of its rows (a scalar for a level
    of one behavior, whose `segments` are None).

    The RMS row norm is the inverse square root of the behavior's mean effective mass, so
    every behavior enters its level at unit scale whatever its units and inertia, while its
    own rows keep their relative metric (a posture's mean-square joint error).

    Args:
        whitened_jacobian: the level's rows J̃ = J W.
        sqrt_weight: √weight of the level's one behavior, or one per segment.
        segments: per behavior the (start, stop) of its rows; None for one behavior.
    """
    rows = len(whitened_jacobian)
    if segments is None:
        assert isinstance(sqrt_weight, float)
        mean = float(np.vdot(whitened_jacobian, whitened_jacobian)) / rows
        # Weights only trade behaviors off inside a level: a lone behavior is at unit scale.
        active = sqrt_weight > 0.0 and mean > 1e-24
        return 1.0 / math.sqrt(mean) if active else 0.0
    assert isinstance(sqrt_weight, list)
    # Relative weights, so that a common factor changes neither ranks nor torques.
    largest = max(sqrt_weight)
    scale = np.zeros(rows)
    for weight, (start, stop) in zip(sqrt_weight, segments, strict=True):
        block = whitened_jacobian[start:stop]
        mean = float(np.vdot(block, block)) / (stop - start)
        if weight > 0.0 and mean > 1e-24:
            scale[start:stop] = weight / largest / math.sqrt(mean)
    return scale


@dataclass(slots=True)
class ExactLevels:
    """The leading levels solved together (`exact_leading_levels`).

    Attributes:
        forces: per level done its whitened force (n x levels).
        smallest: per level done its smallest normalized singular value.
        directions: Q, the orthonormal whitened directions the levels take (rows).
    """

    forces: np.ndarray
    smallest: list[float]
    directions: np.ndarray

    @property
    def count(self) -> int:
        return len(self.smallest)


def exact_leading_levels(
    whitened_jacobian: np.ndarray,
    scale: np.ndarray,
    starts: list[int],
    command: np.ndarray,
    drift: np.ndarray,
    bias_whitened: np.ndarray,
    exact_eigenvalue: float,
    free: np.ndarray | None = None,
    whitened_force: np.ndarray | None = None,
) -> ExactLevels | None:
    """The leading levels that are controlled exactly, solved together.

    While every level is controlled exactly (each normalized singular value of its
    task-consistent Jacobian at or above ``singular_floor`` and above the rank band, no
    barrier row or schedule partial), the hierarchy is Gram-Schmidt on the stacked normalized
    rows B̂ = [B̂_1; B̂_2; …] in priority order. With the Cholesky factor L of B̂ B̂ᵀ, the rows
    of Q = L⁻¹ B̂ are, level by level, the orthonormal directions each level adds to those
    above; the block L_kk gives the level's task-consistent Gram matrix,
    B̂_k Z_k B̂_kᵀ = L_kk L_kkᵀ (a Schur complement), whose eigenvalues decide it; and with
    t_k = Ŝ_k (F*_k + J̃_k h̃ − J̇_k v), the force of level k is Q_kᵀ (L⁻¹ t)_k, which compensates
    the acceleration the levels above induce in it (eq. 19) since B̂_k Q_jᵀ = 0 for j below k.
    The space left is Z = I − Qᵀ Q. This is what the level-by-level descent computes, in a
    handful of products instead of two dozen per level.

    Below levels that left an orthogonal projector Z (every level above controlled its
    directions fully, as in a branch of a blend), the same holds with the rows projected,
    B̂ = Ŝ J̃ Z: then Q = L⁻¹ B̂ lies in range(Z), the targets also compensate the force
    ũ_< of the levels above, t_k = Ŝ_k (F*_k − J̃_k (ũ_< − h̃) − J̇_k v), and the space left is
    Z − Qᵀ Q.

    Args:
        whitened_jacobian: the candidate levels' stacked rows J̃ (at most n of them).
        scale: per row its scale Ŝ (`row_scale` of its level).
        starts: per candidate level its first row.
        command, drift: per row F* and J̇ v.
        bias_whitened: h̃.
        exact_eigenvalue: λ_e, the square of the smallest normalized singular value that is
            controlled exactly.
        free: Z, the orthogonal projector the levels above leave (None: the identity).
        whitened_force: ũ_<, their force (None: no level above).

    Returns:
        The leading candidate levels that are exact (as many as there are, from the first);
        None when the first is not.
    """
    starts = list(starts)
    rows = len(whitened_jacobian)
    normalized = scale[:, None] * whitened_jacobian
    if free is not None:
        normalized = normalized @ free
    gram = normalized @ normalized.T
    factor = eigenpy.LLT(gram)
    # A singular level (a duplicate behavior, a zero weight) fails the whole factorization;
    # the levels above it may still be exact, so levels are dropped from the end until the
    # rest factorizes (the leading block of a Cholesky factor is the leading block's factor).
    while factor.info() != eigenpy.ComputationInfo.Success and len(starts) > 1:
        rows = starts.pop()
        factor = eigenpy.LLT(gram[:rows, :rows])
    if factor.info() != eigenpy.ComputationInfo.Success:
        return None
    lower = factor.matrixL()
    smallest = []
    for begin, end in zip(starts, [*starts[1:], rows], strict=True):
        block = lower[begin:end, begin:end]
        eigenvalues = symmetric_eigenvalues(block @ block.T)
        if eigenvalues[0] < exact_eigenvalue:
            break
        smallest.append(math.sqrt(eigenvalues[0]))
    done = len(smallest)
    if done == 0:
        return None
    if done < len(starts):
        rows = starts[done]
        del starts[done:]
        lower = lower[:rows, :rows]
        factor = eigenpy.LLT(gram[:rows, :rows])
    normalized, scale = normalized[:rows], scale[:rows]
    whitened_jacobian = whitened_jacobian[:rows]
    # L⁻¹ = (L⁻ᵀ)ᵀ, and L⁻ᵀ = (L Lᵀ)⁻¹ L.
    inverse_lower = factor.solve(lower).T
    directions = inverse_lower @ normalized
    if whitened_force is None:
        target = scale * (command[:rows] + whitened_jacobian @ bias_whitened - drift[:rows])
    else:
        induced = whitened_jacobian @ (whitened_force - bias_whitened) + drift[:rows]
        target = scale * (command[:rows] - induced)
    # Column i: the force along direction i; the levels' forces sum their own directions.
    contributions = directions.T * (inverse_lower @ target)
    forces = np.add.reduceat(contributions, starts, axis=1)
    return ExactLevels(forces, smallest, directions)


def fills_free_space(
    projected: np.ndarray,
    free: np.ndarray | None,
    exact_identity: np.ndarray,
    unit_minus_exact_identity: np.ndarray,
) -> eigenpy.LLT | None:
    """The LLT factor of B̂ᵀ B̂ + (I − Z) when the level controls all of the free space.

    With Z the orthogonal projector onto the free space and B̂ = Ŝ J̃ Z, a level whose
    normalized singular values on range(Z) all reach the exact range (``singular_floor``,
    and above the rank band) is controlled exactly in every free direction: its least-norm
    least-squares solution is (B̂ᵀ B̂ + (I − Z))⁻¹ B̂ᵀ r, since B̂ᵀ B̂ acts on range(Z) and I − Z
    on the rest. This is what the eigendecomposition of B̂ B̂ᵀ gives, without the
    decomposition (the largest cost of a posture level). The test is one Cholesky
    factorization: with λ_e the square of that singular value, B̂ᵀ B̂ + (I − Z) − λ_e I is
    positive definite exactly when every singular value on range(Z) exceeds √λ_e (the
    settings keep λ_e below 1, the eigenvalue of I − Z on the rest; were it not, the test
    would fail and the level be decomposed as any other).

    Args:
        projected: B̂, the level's normalized rows in the free space.
        free: Z (None: the identity, no level above).
        exact_identity, unit_minus_exact_identity: λ_e I and (1 − λ_e) I.

    Returns:
        The factorization (an `eigenpy.LLT`), or None when a free direction is weak or
        uncontrollable.
    """
    normal = projected.T @ projected
    # B̂ᵀ B̂ + (I − Z) − λ_e I, and the same without the shift.
    shifted = (
        normal - exact_identity if free is None else normal + (unit_minus_exact_identity - free)
    )
    if eigenpy.LLT(shifted).info() != eigenpy.ComputationInfo.Success:
        return None
    return eigenpy.LLT(shifted + exact_identity)


@dataclass(slots=True)
class KeptDirections:
    """A level's directions above the rank band's low end, and how much of each to invert.

    Attributes:
        eigenvalues: λ of the kept directions (ascending).
        vectors: their eigenvectors u_i (columns, in the level's rows).
        controlled: their controlled fractions c; None when all are fully controlled.
        inverse: c / max(λ, floor²) (1 / λ when all are controlled exactly), the blended,
            floored inverse of each.
    """

    eigenvalues: np.ndarray
    vectors: np.ndarray
    controlled: np.ndarray | None
    inverse: np.ndarray | float


def controlled_fraction(
    eigenvalues: np.ndarray, high: float, vectors: np.ndarray, activation: np.ndarray | None
) -> np.ndarray | None:
    """Per kept direction: its rank blend times the activation of the rows it involves.

    None when every direction is fully controlled (all above the rank band, no activation).
    """
    full_rank = eigenvalues[0] >= high
    if activation is None:
        return None if full_rank else rank_blend_eigenvalues(eigenvalues, high)
    involvement = (vectors * vectors).T @ activation
    return involvement if full_rank else rank_blend_eigenvalues(eigenvalues, high) * involvement


def kept_directions(
    eigenvalues: np.ndarray,
    eigenvectors: np.ndarray,
    activation: np.ndarray | None,
    band: tuple[float, float],
    eigenvalue_floor: float,
) -> KeptDirections | None:
    """A level's directions above the rank band's low end, and how much of each to invert.

    Args:
        eigenvalues, eigenvectors: of the level's normalized Gram matrix, ascending.
        activation: per row its activation (None: every row fully active).
        band: (low, high) eigenvalues of the rank blend (dropped below, kept above).
        eigenvalue_floor: floor² of the inverse (``singular_floor`` squared).

    Returns:
        None when no direction is kept.
    """
    low, high = band
    # Ascending eigenvalues: the dropped directions come first.
    first = 0 if eigenvalues[0] > low else int(np.searchsorted(eigenvalues, low, "right"))
    if first == len(eigenvalues):
        return None
    kept, vectors = eigenvalues[first:], eigenvectors[:, first:]
    controlled = controlled_fraction(kept, high, vectors, activation)
    if controlled is None and kept[0] >= eigenvalue_floor:
        return KeptDirections(kept, vectors, None, 1.0 / kept)
    inverse = 1.0 / np.maximum(kept, eigenvalue_floor)
    return KeptDirections(
        kept, vectors, controlled, inverse if controlled is None else controlled * inverse
    )


@dataclass(slots=True)
class LevelDirections:
    """A level's eigendecomposition in the free space (`level_directions`).

    Attributes:
        eigenvalues: all eigenvalues of B̂ B̂ᵀ, ascending (for the diagnostics).
        kept: the kept directions; None when there are none.
        sigma: √λ of the kept directions.
        basis: their orthonormal whitened directions B̂ᵀ u_i / σ_i (columns).
    """

    eigenvalues: np.ndarray
    kept: KeptDirections | None
    sigma: np.ndarray | None = None
    basis: np.ndarray | None = None


def level_directions(
    projected: np.ndarray,
    activation: np.ndarray | None,
    band: tuple[float, float],
    eigenvalue_floor: float,
) -> LevelDirections:
    """Eigendecomposition of B̂ B̂ᵀ, the kept directions (`kept_directions`) and their
    orthonormal directions in whitened joint space."""
    eigenvalues, eigenvectors = symmetric_eigen(projected @ projected.T)
    kept = kept_directions(eigenvalues, eigenvectors, activation, band, eigenvalue_floor)
    if kept is None:
        return LevelDirections(eigenvalues, None)
    sigma = np.sqrt(kept.eigenvalues)
    # Orthonormal directions of the level in the free space: B̂ᵀ u_i / σ_i.
    basis = projected.T @ (kept.vectors / sigma)
    return LevelDirections(eigenvalues, kept, sigma, basis)


def directions_force(directions: LevelDirections, target: np.ndarray) -> np.ndarray:
    """The whitened force along the kept directions for a normalized target t = Ŝ (F* − ẍ⁻):
    along each, c_i σ_i / max(σ_i², floor²) times its residual (eqs 19-26)."""
    kept = directions.kept
    assert kept is not None and directions.basis is not None and directions.sigma is not None
    return directions.basis @ ((directions.sigma * kept.inverse) * (kept.vectors.T @ target))


def remove_directions(
    free: np.ndarray | None,
    identity: np.ndarray,
    directions: LevelDirections,
    projector: bool,
) -> np.ndarray:
    """Z after a level: the directions it controls leave the free space, as far as it controls
    them, Z ← Z (I − V diag(s) Vᵀ), s = 1 − √(1 − c).

    Args:
        free: Z before the level (None: the identity).
        identity: I (n x n).
        directions: the level's kept directions.
        projector: Z is an orthogonal projector (every level above controlled its directions
            fully), which leaves the directions it spans unchanged (Z B̂ᵀ = B̂ᵀ).
    """
    kept, basis = directions.kept, directions.basis
    assert kept is not None and basis is not None
    if kept.controlled is None:
        taken = basis
    else:
        taken = basis * (1.0 - np.sqrt(np.maximum(1.0 - kept.controlled, 0.0)))
    if not projector:
        assert free is not None
        taken = free @ taken
    return (identity if free is None else free) - taken @ basis.T


def own_inertia_force(
    scaled_jacobian: np.ndarray,
    projected: np.ndarray,
    own_target: np.ndarray,
    activation: np.ndarray | None,
    band: tuple[float, float],
    eigenvalue_floor: float,
) -> np.ndarray:
    """Eq. (28): Γ = J_{k|<k}ᵀ (Λ_k F*_k + μ_k + p_k), with the level's own inertia Λ_k.

    In whitened coordinates Λ_k (F* + J A⁻¹ h − J̇ v) becomes S (Ĵ Ĵᵀ)⁺ S (…) with the
    unprojected scaled Jacobian Ĵ, and J_{k|<k}ᵀ = A W Z B̂ᵀ S⁻¹.

    Args:
        scaled_jacobian: Ĵ = Ŝ J̃, the level's normalized rows before projection.
        projected: B̂ = Ĵ Z.
        own_target: Ŝ (F* + J̃ h̃ − J̇ v).
    """
    kept = kept_directions(
        *symmetric_eigen(scaled_jacobian @ scaled_jacobian.T), activation, band, eigenvalue_floor
    )
    if kept is None:
        return np.zeros(projected.shape[1])
    vectors = kept.vectors
    return projected.T @ (vectors @ (kept.inverse * (vectors.T @ own_target)))


def free_space_force(
    free: np.ndarray | None,
    free_rank: int | None,
    free_target: np.ndarray,
    whitened_force: np.ndarray,
) -> np.ndarray:
    """The whitened force of what no level controls: the free target (gravity compensation
    and joint damping) less what the levels give, in the space they leave, Z Zᵀ (ũ_free − ũ)."""
    if free_rank == 0:
        return np.zeros(len(whitened_force))
    remainder = free_target - whitened_force
    return remainder if free is None else free @ (free.T @ remainder)
