"""Small linear-algebra helpers of the controller: symmetric eigendecompositions through Eigen
and the rank blend of a direction's controlled fraction."""

from __future__ import annotations

import eigenpy
import numpy as np


def symmetric_eigen(matrix: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues (ascending) and orthonormal eigenvectors of a symmetric matrix.

    Eigen's self-adjoint solver, through eigenpy (which Pinocchio ships): for the matrices of a
    control tick (3 to 40 rows) it costs a fraction of `numpy.linalg.eigh`, whose fixed
    overhead per call alone exceeds a 3 x 3 solve.
    """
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
