"""Pydantic's validation errors as one ``file:line:col: field: message`` line per problem.

A location of pydantic's is followed through the models' annotations to the YAML path a user
wrote (union tags dropped), and the error is worded with what the field accepts: its bounds, its
choices (with the nearest one), its length, the forms of a hand-discriminated union.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from types import UnionType
from typing import Annotated, Any, Literal, Union, get_args, get_origin

from annotated_types import MaxLen, MinLen
from pydantic import BaseModel, Tag
from pydantic.fields import FieldInfo
from pydantic_core import ErrorDetails

from wbcspec.behavior_file.yaml_source import YamlDocument, YamlPath
from wbcspec.errors import (
    Diagnostic,
    Severity,
    format_name_list,
    nearest_names,
    quoted,
    unknown_name_message,
)
from wbcspec.tasks.fields import (
    _FORM_ERROR,
    _FORM_HINTS,
    _NAME_PATTERN,
    _PROBLEM_ERROR,
    _TAG_PREFIX,
    AXES_CHOICES,
    _FormHint,
)
from wbcspec.tasks.registry import type_names

# The error type of a behavior whose `type` is missing or unknown (the behaviors' union).
BEHAVIOR_TYPE_ERROR = "wbc_behavior_type"


def located(
    document: YamlDocument, loc: tuple, message: str, severity: Severity = "error"
) -> Diagnostic:
    """An error (or warning) at the node ``loc`` of the file; its field path is derived from
    ``loc``."""
    return Diagnostic(document.location(loc), ".".join(map(str, loc)), message, severity)


def diagnostic(details: ErrorDetails, document: YamlDocument, root: type[BaseModel]) -> Diagnostic:
    """One pydantic error of validating ``document`` against the model ``root``, located in the
    document and worded for a user."""
    path, annotation = resolve(details["loc"], root)
    try:
        extra_path, message, prefer_key = word_error(details, path, annotation, root)
    except Exception:
        # A slip in the wording must never hide the error itself: fall back to pydantic's words.
        extra_path, message, prefer_key = (), details["msg"], False
    path = (*path, *extra_path)
    return Diagnostic(
        location=document.location(path, prefer_key=prefer_key),
        field=".".join(str(part) for part in path),
        message=message,
    )


def _unwrap(annotation: Any) -> tuple[Any, list[Any]]:
    """Strips ``Annotated`` layers, returning the bare type and all their metadata."""
    metadata: list[Any] = []
    while get_origin(annotation) is Annotated:
        annotation, *layer = get_args(annotation)
        for item in layer:
            metadata += item.metadata if isinstance(item, FieldInfo) else [item]
    return annotation, metadata


def _field_annotation(field: FieldInfo) -> Any:
    # Pydantic moves a field's Annotated metadata (length bounds...) out of its annotation.
    if field.metadata:
        return Annotated[(field.annotation, *field.metadata)]
    return field.annotation


def _is_tag_like(element: str | int) -> bool:
    # Our union tags, and the branch names / dict-key markers pydantic puts in locations.
    return isinstance(element, str) and (
        element.startswith(_TAG_PREFIX) or "[" in element or "(" in element
    )


def step(annotation: Any, element: str | int) -> tuple[Any, bool]:
    """Follows one location element through the type annotations.

    Returns:
        The annotation below, or None when unknown; and whether the element was a union tag
        (which is not part of the YAML path).
    """
    if annotation is None:
        return None, _is_tag_like(element)
    bare, _ = _unwrap(annotation)
    if get_origin(bare) in (Union, UnionType):
        members = [member for member in get_args(bare) if member is not type(None)]
        for member in members:
            tags = [item.tag for item in _unwrap(member)[1] if isinstance(item, Tag)]
            if element in tags:
                return member, True
        if len(members) == 1:  # Optional[X]
            return step(members[0], element)
        return None, _is_tag_like(element)
    if isinstance(bare, type) and issubclass(bare, BaseModel):
        field = bare.model_fields.get(element) if isinstance(element, str) else None
        return (None if field is None else _field_annotation(field)), False
    if get_origin(bare) is list and isinstance(element, int):
        return get_args(bare)[0], False
    if get_origin(bare) is dict and isinstance(element, str):
        return (None, True) if _is_tag_like(element) else (get_args(bare)[1], False)
    return None, _is_tag_like(element)


def resolve(loc: Sequence[str | int], root: Any) -> tuple[YamlPath, Any]:
    """Turns a pydantic error location below the model ``root`` into a YAML path, and finds the
    annotation there."""
    path: list[str | int] = []
    annotation: Any = root
    for element in loc:
        annotation, is_tag = step(annotation, element)
        if not is_tag:
            path.append(element)
    return tuple(path), annotation


def _model_of(annotation: Any) -> type[BaseModel] | None:
    bare, _ = _unwrap(annotation)
    if get_origin(bare) in (Union, UnionType):
        members = [member for member in get_args(bare) if member is not type(None)]
        if len(members) != 1:
            return None
        bare, _ = _unwrap(members[0])
    return bare if isinstance(bare, type) and issubclass(bare, BaseModel) else None


def _format_number(value: Any) -> str:
    if isinstance(value, float):
        if math.isnan(value):
            return ".nan"
        if math.isinf(value):
            return ".inf" if value > 0 else "-.inf"
        if value.is_integer() and abs(value) < 1e16:
            return str(int(value))
        return repr(value)
    text = str(value)
    return text if len(text) <= 30 else text[:29] + "…"


def _describe(value: Any) -> str:
    """Words a YAML value for 'got ...' in messages."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return f"the integer {_format_number(value)}"
    if isinstance(value, float):
        return f"the number {_format_number(value)}"
    if isinstance(value, str):
        return f"the string {quoted(value)}"
    if isinstance(value, list):
        return "a list"
    if isinstance(value, dict):
        return "a mapping"
    return type(value).__name__


_EXPECTED_BY_TYPE = {
    "float_type": "a number",
    "float_parsing": "a number",
    "int_type": "an integer",
    "int_parsing": "an integer",
    "int_from_float": "an integer",
    "string_type": "a string",
    "bool_type": "true or false",
    "bool_parsing": "true or false",
    "list_type": "a list",
    "dict_type": "a mapping",
    "model_type": "a mapping",
    "model_attributes_type": "a mapping",
}
_YAML11_BOOLEANS = {"yes", "no", "on", "off", "y", "n"}
_BOUND_SYMBOLS = {
    "greater_than": ("gt", ">"),
    "greater_than_equal": ("ge", ">="),
    "less_than": ("lt", "<"),
    "less_than_equal": ("le", "<="),
}


def _length_bounds(annotation: Any) -> tuple[int | None, int | None]:
    minimum = maximum = None
    for item in _unwrap(annotation)[1]:
        if isinstance(item, MinLen):
            minimum = item.min_length
        elif isinstance(item, MaxLen):
            maximum = item.max_length
    return minimum, maximum


def _plural(count: int, noun: str) -> str:
    return f"{count} {noun}{'' if count == 1 else 's'}"


def word_error(
    details: ErrorDetails, path: YamlPath, annotation: Any, root: Any
) -> tuple[YamlPath, str, bool]:
    """Words one pydantic error for a user.

    Returns:
        Elements to append to the path (to point deeper than pydantic did), the message, and
        whether the location is best given at the key rather than the value.
    """
    kind = details["type"]
    value = details["input"]
    context = details.get("ctx") or {}
    if kind == "missing":
        return (), "required field is missing", False
    if kind == "extra_forbidden":
        model = _model_of(resolve(details["loc"][:-1], root)[1])
        choices = list(model.model_fields) if model is not None else []
        return (), unknown_name_message("field", str(path[-1]), choices), True
    if kind == _PROBLEM_ERROR:
        return (), str(context["message"]), False
    if kind == BEHAVIOR_TYPE_ERROR:
        return _behavior_type_message(value)
    if kind == _FORM_ERROR and details["msg"] in _FORM_HINTS:
        return _form_message(value, _FORM_HINTS[details["msg"]])
    if kind == "finite_number":
        return (), f"must be a finite number, got {_format_number(value)}", False
    if kind in _EXPECTED_BY_TYPE:
        message = f"expected {_EXPECTED_BY_TYPE[kind]}, got {_describe(value)}"
        if kind == "bool_type" and str(value).lower() in _YAML11_BOOLEANS:
            # YAML 1.1 habits: PyYAML users expect `yes` to be true.
            message += " (in YAML 1.2, only true and false are booleans)"
        return (), message, False
    if kind in _BOUND_SYMBOLS:
        name, symbol = _BOUND_SYMBOLS[kind]
        bound = _format_number(context[name])
        return (), f"must be {symbol} {bound}, got {_format_number(value)}", False
    if kind == "literal_error":
        return (), _literal_message(value, annotation, str(context.get("expected", ""))), False
    if kind in ("too_short", "too_long"):
        return (), _length_message(kind, context, annotation), False
    if kind == "string_too_short":
        return (), "must not be empty", False
    if kind == "string_pattern_mismatch" and context.get("pattern") == _NAME_PATTERN:
        return (
            (),
            (
                "must be a name made of letters, digits, '_' and '-', not starting with a digit or "
                f"'-'; got {_describe(value)}"
            ),
            False,
        )
    if kind == "value_error":
        return (), str(details["msg"]).removeprefix("Value error, "), False
    return (), str(details["msg"]), False


def _literal_message(value: Any, annotation: Any, expected: str) -> str:
    bare, _ = _unwrap(annotation)
    choices = [str(choice) for choice in get_args(bare)] if get_origin(bare) is Literal else []
    if tuple(choices) == AXES_CHOICES:
        return (
            "must be a non-empty subset of 'xyz' in that order, without repeats (x, y, z, xy, "
            f"xz, yz or xyz); got {_describe(value)}"
        )
    listed = ", ".join(quoted(choice) for choice in choices) if choices else expected
    message = f"must be one of {listed}; got {_describe(value)}"
    suggestions = nearest_names(value, choices, n=1) if isinstance(value, str) else []
    return message + (f" (did you mean {quoted(suggestions[0])}?)" if suggestions else "")


def _length_message(kind: str, context: dict[str, Any], annotation: Any) -> str:
    actual = context.get("actual_length")
    if context.get("field_type") == "Dictionary":
        return f"must have at least {_plural(context['min_length'], 'entry')}"
    minimum, maximum = _length_bounds(annotation)
    minimum = minimum if minimum is not None else context.get("min_length")
    maximum = maximum if maximum is not None else context.get("max_length")
    got = f", got {actual}" if actual is not None else ""
    if minimum is not None and minimum == maximum:
        return f"expected exactly {_plural(minimum, 'item')}{got}"
    if kind == "too_short":
        return f"expected at least {_plural(minimum or 1, 'item')}{got}"
    return f"expected at most {_plural(maximum or 0, 'item')}{got}"


def _behavior_type_message(value: Any) -> tuple[YamlPath, str, bool]:
    types = type_names()
    valid = ", ".join(types)
    if not isinstance(value, dict):
        message = (
            f"expected a behavior (a mapping with 'type', 'name', ...), got {_describe(value)}"
        )
        return (), message, False
    if "type" not in value:
        return ("type",), f"required field is missing (one of: {valid})", False
    behavior_type = value["type"]
    if not isinstance(behavior_type, str):
        return ("type",), f"expected one of: {valid}; got {_describe(behavior_type)}", False
    suggestions = nearest_names(behavior_type, types, n=1)
    hint = f"did you mean {quoted(suggestions[0])}? " if suggestions else ""
    return ("type",), f"unknown behavior type {quoted(behavior_type)} ({hint}valid: {valid})", False


def _form_message(value: Any, hint: _FormHint) -> tuple[YamlPath, str, bool]:
    if not isinstance(value, dict):
        return (), f"expected {hint.expected}; got {_describe(value)}", False
    mixed = [group for group in hint.exclusive if any(key in value for key in group)]
    if len(mixed) > 1:
        groups = " or ".join("{" + ", ".join(group) + "}" for group in mixed)
        return (), f"give either {groups}, not both", False
    for key in value:
        suggestions = nearest_names(str(key), hint.fields, n=1)
        if suggestions:
            message = f"unknown field {quoted(str(key))} (did you mean {quoted(suggestions[0])}?)"
            return (key,), message, True
    keys = format_name_list([str(key) for key in value]) or "none"
    return (), f"expected {hint.expected}; got a mapping with keys: {keys}", False
