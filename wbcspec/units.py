"""How errors are shown to a user: lengths in millimetres, angles and the rest as they are."""

from __future__ import annotations


def display_scale(unit: str) -> float:
    """Factor from a behavior's unit to the unit it is shown in."""
    return 1000.0 if unit == "m" else 1.0


def display_unit(unit: str) -> str:
    """The unit errors in ``unit`` are shown in ("mm" for "m")."""
    return "mm" if unit == "m" else unit
