"""Dotted paths into a behavior file's mapping and into a run's metrics (a sweep's parameters
and kept metrics name them: ``behaviors.left_elbow.gains.stiffness``, ``tick_time_us.p99``)."""

from __future__ import annotations

import copy
from itertools import pairwise
from typing import Any, cast

from wbcspec.behavior_file.yaml_source import YamlPath
from wbcspec.errors import quoted, unknown_name_message

_RUN_METRICS = (
    "duration_s",
    "ticks",
    "wall_time_s",
    "realtime_factor",
    "diverged",
    "fell",
    "fell_at_s",
    "lowest_root_height_m",
    "saturated_ticks",
    "tick_time_us.median",
    "tick_time_us.p99",
)
_BEHAVIOR_METRICS = ("initial_error", "final_error", "rms_error", "max_error")
_PUSH_METRICS = (
    "applied_ticks",
    "max_body_displacement_m",
    "body_velocity_change_mps.0",
    "body_velocity_change_mps.1",
    "body_velocity_change_mps.2",
)
_SUPPORT_METRICS = ("max_friction_ratio", "unilateral_violation_ticks")


def describe_value(value: Any) -> str:
    if isinstance(value, dict):
        return "a mapping"
    if isinstance(value, list):
        return "a list"
    return quoted(str(value))


def resolve_path(data: dict[str, Any], dotted: str) -> tuple[YamlPath | None, str | None]:
    """Resolves a dotted path into a behavior file's mapping.

    A list entry is named by its index or by its ``name`` field (``behaviors.left_elbow``); the
    index one past the end (0 for a list the file does not have) adds an entry. A mapping key
    that is not in the file yet is taken as given (the schema decides whether the field exists).

    Returns:
        The path of keys and indices, or None and what is wrong.
    """
    parts = dotted.split(".")
    node: Any = data
    resolved: list[str | int] = []
    for part in parts:
        where = ".".join(str(element) for element in resolved) or "the file"
        if not part:
            return None, f"empty element in the path {quoted(dotted)}"
        if isinstance(node, list):
            if part.isdigit():
                index = int(part)
                if index == len(node):
                    # One past the end: a new entry (a push added to a file that has none).
                    resolved.append(index)
                    node = None
                    continue
                if index > len(node):
                    return None, (
                        f"{where} has {len(node)} entr{'y' if len(node) == 1 else 'ies'}, "
                        f"so no index {index} (index {len(node)} adds an entry)"
                    )
            else:
                names = [entry.get("name") for entry in node if isinstance(entry, dict)]
                if part not in names:
                    return None, unknown_name_message(
                        f"entry of {where}", part, [str(n) for n in names if n]
                    )
                index = names.index(part)
            resolved.append(index)
            node = node[index]
        elif isinstance(node, dict):
            resolved.append(part)
            node = node.get(part)
        elif node is None:
            if part.isdigit() and part != "0":
                return None, (
                    f"the behavior file has no list {quoted(where)}: index 0 starts a new one, "
                    f"not {part}"
                )
            resolved.append(int(part) if part.isdigit() else part)
        else:
            return (
                None,
                f"{where} is a single value ({describe_value(node)}), it has no field {part}",
            )
    return tuple(resolved), None


def set_path(data: dict[str, Any], path: YamlPath, value: Any) -> None:
    """Writes a value at a path, making the mappings and list entries it needs on the way."""
    node: Any = data
    for element, below in pairwise(path):
        empty: Any = [] if isinstance(below, int) else {}
        if isinstance(node, list) and element == len(node):
            node.append(empty)
        elif isinstance(node, dict) and node.get(element) is None:
            node[element] = empty
        node = cast(Any, node)[element]  # a list or a mapping, as the path's element says
    if isinstance(node, list) and path[-1] == len(node):
        node.append(copy.deepcopy(value))
    else:
        cast(Any, node)[path[-1]] = copy.deepcopy(value)


def metric_value(metrics: dict[str, Any], dotted: str) -> Any:
    """The value of a metric path in a run's metrics (a behavior by name); None when absent."""
    node: Any = metrics
    for part in dotted.split("."):
        if isinstance(node, dict):
            node = node.get(part)
        elif isinstance(node, list):
            if part.isdigit():
                node = node[int(part)] if int(part) < len(node) else None
            else:
                node = next(
                    (item for item in node if isinstance(item, dict) and item.get("name") == part),
                    None,
                )
        else:
            return None
        if node is None:
            return None
    return node


def known_metrics(behavior: dict[str, Any]) -> list[str]:
    """Every scalar metric path a run of this behavior file reports."""
    known: list[str] = list(_RUN_METRICS)
    for entry in behavior.get("behaviors") or []:
        if isinstance(entry, dict) and isinstance(entry.get("name"), str):
            known += [f"behaviors.{entry['name']}.{name}" for name in _BEHAVIOR_METRICS]
    for index, _ in enumerate(behavior.get("pushes") or []):
        known += [f"pushes.{index}.{name}" for name in _PUSH_METRICS]
    if behavior.get("base") == "floating":
        known += [f"supports.{name}" for name in _SUPPORT_METRICS]
        contacts = behavior.get("contacts") or ["left_foot", "right_foot"]
        known += [f"supports.max_displacement_m.{name}" for name in contacts]
    return known


def default_metrics(behavior: dict[str, Any]) -> list[str]:
    names = [
        entry["name"]
        for entry in behavior.get("behaviors") or []
        if isinstance(entry, dict) and isinstance(entry.get("name"), str)
    ]
    return ["diverged", "fell"] + [
        f"behaviors.{name}.{kind}" for name in names for kind in ("rms_error", "max_error")
    ]
