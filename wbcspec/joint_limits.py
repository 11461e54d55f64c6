"""When a joint reaches a limit of its range: the recording's events and the run's summary."""

from __future__ import annotations

import numpy as np

LIMIT_TOLERANCE = 1e-3
"""A joint within this of a limit, or past it, has reached it [rad, or m for a slide joint]."""


def limit_side(positions: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """Per position, +1 at the upper limit, -1 at the lower one, 0 in between.

    Args:
        positions: joint positions, the joints along the last axis [rad or m].
        lower, upper: the joints' limits (±inf for an unlimited joint).
    """
    side = np.zeros(np.shape(positions), dtype=np.int8)
    side[positions >= upper - LIMIT_TOLERANCE] = 1
    side[positions <= lower + LIMIT_TOLERANCE] = -1
    return side


class LimitWatch:
    """Which joints reach a limit during a run, when first and for how many ticks.

    Args:
        names: the joints' names.
        lower, upper: their limits.
    """

    def __init__(self, names: list[str], lower: np.ndarray, upper: np.ndarray) -> None:
        self.names = names
        self.lower = np.asarray(lower, dtype=float)
        self.upper = np.asarray(upper, dtype=float)
        # The positions from which a joint has reached a limit (the same subtraction as
        # `limit_side`'s, done once).
        self.upper_reached = self.upper - LIMIT_TOLERANCE
        self.lower_reached = self.lower + LIMIT_TOLERANCE
        self.first: dict[tuple[int, int], float] = {}
        self.ticks: dict[tuple[int, int], int] = {}

    def update(self, time: float, positions: np.ndarray, excursion: float | None = None) -> None:
        """Check one tick's joint positions (one vector comparison while no joint is at a limit).

        Args:
            time: the tick's time [s].
            positions: the joints' positions [rad or m].
            excursion: the caller's max over the joints of max(lower − q, q − upper), when it has
                it (`wbcspec.loop.RunHealth`): minus the distance of the joint nearest a limit.
                Below −2 `LIMIT_TOLERANCE` every joint is more than the tolerance from both of
                its limits (rounding moves either figure by some 1e-16 m), so no comparison is
                needed.
        """
        if not self.names:
            return
        if excursion is not None and excursion < -2.0 * LIMIT_TOLERANCE:
            return
        at = (positions >= self.upper_reached) | (positions <= self.lower_reached)
        if not at.any():
            return
        for joint in np.flatnonzero(at).tolist():
            key = (joint, 1 if positions[joint] >= self.upper_reached[joint] else -1)
            self.first.setdefault(key, time)
            self.ticks[key] = self.ticks.get(key, 0) + 1

    def events(self, control_dt: float) -> list[dict]:
        """Per joint and side reached, in the order first reached: the metrics' entries."""
        entries = []
        for (joint, side), first in sorted(self.first.items(), key=lambda item: item[1]):
            limit = self.upper[joint] if side > 0 else self.lower[joint]
            entries.append(
                {
                    "joint": self.names[joint],
                    "side": "upper" if side > 0 else "lower",
                    "limit": float(limit),
                    "first_s": first,
                    "time_at_limit_s": self.ticks[(joint, side)] * control_dt,
                }
            )
        return entries
