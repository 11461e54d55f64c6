"""The controllers of wbcspec, by name.

A module of its own so that the schema and the command line can name them without importing the
numerics of `wbcspec.control`.
"""

from __future__ import annotations

from typing import Literal, get_args

ControllerName = Literal[
    "dynamically_consistent", "non_dynamically_consistent", "weighted_qp", "hierarchical_qp"
]
# The default first: eqs. 17-26, then eq. 28 of Khatib, Sentis, Park and Warren (2004); then the
# field's QP formulations (`wbcspec.qp_controllers`): soft priorities by weights, and a strict
# hierarchy of QPs in the Euclidean metric of the accelerations.
CONTROLLERS: tuple[ControllerName, ...] = get_args(ControllerName)
# The paper's two, which `wbcspec.control.PrioritizedController` implements.
PAPER_CONTROLLERS: tuple[ControllerName, ...] = CONTROLLERS[:2]
