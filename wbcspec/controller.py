"""The prioritized whole-body torque controller, now the package `wbcspec.control`; this module
keeps the old import path."""

from wbcspec.control import (
    MAX_BLENDS,
    ControllerName,
    ControllerSettings,
    ControlOutput,
    Level,
    LevelDiagnostics,
    PrioritizedController,
    Stack,
    rank_blend_eigenvalues,
    symmetric_eigen,
    symmetric_eigenvalues,
)

__all__ = [
    "MAX_BLENDS",
    "ControlOutput",
    "ControllerName",
    "ControllerSettings",
    "Level",
    "LevelDiagnostics",
    "PrioritizedController",
    "Stack",
    "rank_blend_eigenvalues",
    "symmetric_eigen",
    "symmetric_eigenvalues",
]
