"""The paper's two controllers, as the force law each level follows.

Both project a level's force with the same task-consistent Jacobian, J_{k|<k}ᵀ = A W Z B̂ᵀ S⁻¹
(`wbcspec.control.kernels`); they differ in what the level inverts and what it compensates:

* **dynamically consistent** (eqs 17-26): Γ_k = J_{k|<k}ᵀ Λ_{k|<k} (F*_k − ẍ⁻_k), the level's
  inertia in the space the levels above leave and the acceleration ẍ⁻_k = J_k A⁻¹ (Γ_<k − h) +
  J̇_k v they already induce in it compensated, so that ẍ_k = F*_k along every direction it
  controls. Its leading exact levels can be solved together
  (`wbcspec.control.kernels.exact_leading_levels`).
* **non-dynamically consistent** (eq. 28): Γ_k = J_{k|<k}ᵀ (Λ_k F*_k + μ_k + p_k), the level's
  own unprojected inertia and no compensation of ẍ⁻_k. Its first level, having no level above,
  is the dynamically consistent one's (and so are the supports of a floating base, level 0).

A level law gives a level's whitened force in the two cases of the descent: the level takes
every direction left (one Cholesky solve), or its kept directions are known from its
eigendecomposition.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import eigenpy
import numpy as np

from wbcspec.control import kernels
from wbcspec.control.stacking import StackedLevel
from wbcspec.controller_names import ControllerName


@dataclass(slots=True)
class WhitenedLevel:
    """A level's stacked rows in whitened coordinates, before the free space projects them.

    Attributes:
        stacked: the level's acting rows.
        whitened_jacobian: J̃ = J W.
        scale: Ŝ, per row (or one for a level of one behavior; `kernels.row_scale`).
        scaled_jacobian: Ĵ = Ŝ J̃.
    """

    stacked: StackedLevel
    whitened_jacobian: np.ndarray
    scale: np.ndarray | float
    scaled_jacobian: np.ndarray

    @classmethod
    def of(cls, stacked: StackedLevel, whitening: np.ndarray) -> WhitenedLevel:
        whitened_jacobian = stacked.jacobian @ whitening
        scale = kernels.row_scale(whitened_jacobian, stacked.sqrt_weight, stacked.segments)
        if stacked.segments is None:
            scaled_jacobian = scale * whitened_jacobian
        else:
            assert isinstance(scale, np.ndarray)
            scaled_jacobian = scale[:, None] * whitened_jacobian
        return cls(stacked, whitened_jacobian, scale, scaled_jacobian)

    def own_target(self, bias_whitened: np.ndarray) -> np.ndarray:
        """Ŝ (F* + J̃ h̃ − J̇ v): the level's task acceleration written for ũ, with nothing of
        the levels above."""
        stacked = self.stacked
        return self.scale * (
            stacked.command + self.whitened_jacobian @ bias_whitened - stacked.drift
        )


class LevelLaw(Protocol):
    """How a level turns its target into a whitened force."""

    def fill_force(
        self,
        level: WhitenedLevel,
        projected: np.ndarray,
        normal: eigenpy.LLT,
        whitened_force: np.ndarray,
        bias_whitened: np.ndarray,
    ) -> np.ndarray:
        """The force of a level that takes every free direction, with the factor of
        B̂ᵀ B̂ + (I − Z) (`kernels.fills_free_space`)."""
        ...

    def directions_force(
        self,
        level: WhitenedLevel,
        projected: np.ndarray,
        directions: kernels.LevelDirections,
        whitened_force: np.ndarray,
        bias_whitened: np.ndarray,
    ) -> np.ndarray:
        """The force along the level's kept directions (some kept)."""
        ...

    def bounded_target(
        self,
        level: WhitenedLevel,
        rows: np.ndarray,
        whitened_total: np.ndarray,
        bias_whitened: np.ndarray,
    ) -> np.ndarray:
        """The level's target for the bounded solve (`wbcspec.control.bounds`), over its
        normalized rows B̂ = Ŝ J̃ given as `rows`."""
        ...


class CompensatedLaw:
    """Eqs 17-26: Ŝ (F* − ẍ⁻) solved in the free space, least squares and least norm."""

    @staticmethod
    def target(
        level: WhitenedLevel, whitened_force: np.ndarray, bias_whitened: np.ndarray
    ) -> np.ndarray:
        """Ŝ (F* − ẍ⁻): what is left for the level to add to the acceleration the levels
        above and the bias already produce in it."""
        stacked = level.stacked
        induced = level.whitened_jacobian @ (whitened_force - bias_whitened) + stacked.drift
        return level.scale * (stacked.command - induced)

    def fill_force(self, level, projected, normal, whitened_force, bias_whitened):
        return normal.solve(projected.T @ self.target(level, whitened_force, bias_whitened))

    def directions_force(self, level, projected, directions, whitened_force, bias_whitened):
        target = self.target(level, whitened_force, bias_whitened)
        return kernels.directions_force(directions, target)

    def bounded_target(self, level, rows, whitened_total, bias_whitened):
        return level.own_target(bias_whitened)


@dataclass(frozen=True)
class OwnInertiaLaw:
    """Eq. (28): the level's own unprojected inertia, nothing of the levels above compensated.

    Attributes:
        band: (low, high) eigenvalues of the rank blend.
        eigenvalue_floor: floor² of the inverse.
    """

    band: tuple[float, float]
    eigenvalue_floor: float

    def _force(self, level: WhitenedLevel, projected: np.ndarray, bias_whitened: np.ndarray):
        return kernels.own_inertia_force(
            level.scaled_jacobian,
            projected,
            level.own_target(bias_whitened),
            level.stacked.activation,
            self.band,
            self.eigenvalue_floor,
        )

    def fill_force(self, level, projected, normal, whitened_force, bias_whitened):
        return self._force(level, projected, bias_whitened)

    def directions_force(self, level, projected, directions, whitened_force, bias_whitened):
        return self._force(level, projected, bias_whitened)

    def bounded_target(self, level, rows, whitened_total, bias_whitened):
        # The acceleration the paper's own torque gives the level.
        return rows @ whitened_total


@dataclass(frozen=True)
class PaperController:
    """One of the paper's two controllers: the law of each level, and whether the leading exact
    levels are solved together.

    Attributes:
        name: the controller's name.
        leading_levels_together: the leading levels that are controlled exactly are one
            Gram-Schmidt (`kernels.exact_leading_levels`); only where each level compensates
            the levels above.
        first_law: the law of the first level (the supports on a floating base).
        law_below: the law of every level below it.
    """

    name: ControllerName
    leading_levels_together: bool
    first_law: LevelLaw
    law_below: LevelLaw

    def law(self, index: int) -> LevelLaw:
        """The law of the level at `index` (in the controller's order, the supports first)."""
        return self.first_law if index == 0 else self.law_below


def paper_controller(
    name: ControllerName, band: tuple[float, float], eigenvalue_floor: float
) -> PaperController:
    """The named paper controller with the rank band and floor of its settings."""
    compensated = CompensatedLaw()
    if name == "dynamically_consistent":
        return PaperController(name, True, compensated, compensated)
    if name == "non_dynamically_consistent":
        return PaperController(name, False, compensated, OwnInertiaLaw(band, eigenvalue_floor))
    raise ValueError(f"unknown paper controller '{name}'")
