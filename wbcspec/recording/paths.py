"""Entity paths, labels and colours shared by the recorder, the blueprint and the reader.

Every path part is a plain name: characters Rerun would escape (``/``, spaces, ...) never reach a
path. A name with ``/`` (a support ``support/left_foot``) becomes nested parts
(``/behaviors/support/left_foot``); other characters outside ``[A-Za-z0-9_.-]`` become ``_``.
"""

from __future__ import annotations

import re

from wbcspec.tasks.registry import barrier_types

_UNSAFE = re.compile(r"[^A-Za-z0-9_.\-]")

CONTROLLER_LABELS = {
    "dynamically_consistent": "dynamically consistent",
    "non_dynamically_consistent": "eq. (28)",
    "weighted_qp": "weighted QP",
    "hierarchical_qp": "hierarchical QP",
}
"""Short names of the controllers in legends and view titles (the README's words)."""

CONTROLLER_COLORS = {
    "dynamically_consistent": (40, 120, 230),
    "non_dynamically_consistent": (240, 120, 20),
    "weighted_qp": (40, 170, 90),
    "hierarchical_qp": (200, 50, 170),
}
"""One colour per controller, in every series and 3D view of a comparison (RGB)."""

_OTHER_COLORS = [(40, 170, 90), (200, 50, 170), (120, 90, 200), (190, 160, 20)]
COLOR_NAMES = {
    (40, 120, 230): "blue",
    (240, 120, 20): "orange",
    (40, 170, 90): "green",
    (200, 50, 170): "magenta",
}

BARRIER_TYPES = barrier_types()
"""Behavior types whose error is 0 exactly while they do not act (outside their zone)."""


def part(name: str) -> str:
    """One or more path parts for a name: "/" nests, anything Rerun would escape becomes "_"."""
    parts = [_UNSAFE.sub("_", piece) for piece in str(name).split("/") if piece]
    return "/".join(parts) or "_"


def root(prefix: str) -> str:
    """Entity path of a run's root: "" or "/<prefix>"."""
    return f"/{part(prefix)}" if prefix.strip("/") else ""


def run_color(prefix: str, index: int = 0) -> tuple[int, int, int]:
    """The colour of a run: its controller's, else one of a few distinct others."""
    if prefix in CONTROLLER_COLORS:
        return CONTROLLER_COLORS[prefix]
    return _OTHER_COLORS[index % len(_OTHER_COLORS)]


def run_label(prefix: str) -> str:
    """A run's short label: the controller's short name, else the prefix itself."""
    return CONTROLLER_LABELS.get(prefix, prefix)
