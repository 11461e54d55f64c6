"""The field's two QP formulations of prioritized whole-body control, now the package
`wbcspec.control.qp`; this module keeps the old import path."""

from wbcspec.control.qp import (
    QP_CONTROLLERS,
    AccelerationBounds,
    HierarchicalQPController,
    QPController,
    QPSettings,
    WeightedQPController,
)

__all__ = [
    "QP_CONTROLLERS",
    "AccelerationBounds",
    "HierarchicalQPController",
    "QPController",
    "QPSettings",
    "WeightedQPController",
]
