"""Loading YAML behavior files safely, keeping the source position of every value.

PyYAML on its own is a poor fit for hand-written configuration: it silently keeps the last of two
duplicate keys, expands aliases (so a few hundred bytes can blow up into gigabytes), reads ``1e3``
as a string but ``on``/``no`` as booleans (YAML 1.1), and forgets where each value came from. This
module fixes all of that: it resolves scalars with the YAML 1.2 core schema, refuses what a
behavior file has no use for, collects every problem with its ``file:line:col`` and records the
position of each node so that schema errors found later can point at the offending text.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar, cast

import yaml
from yaml.events import AliasEvent
from yaml.nodes import MappingNode, Node, ScalarNode, SequenceNode

from wbcspec.errors import Diagnostic, SourceLocation, SpecError, in_file_order, quoted

__all__ = [
    "MAX_FILE_SIZE",
    "MAX_NESTING_DEPTH",
    "YamlDocument",
    "YamlPath",
    "load_yaml_source",
]

MAX_FILE_SIZE = 1024 * 1024
"""Largest accepted file, in bytes: a behavior file is a few kilobytes; anything near this size is
a mistake (or an attack) and is refused before parsing."""

MAX_NESTING_DEPTH = 64
"""Deepest accepted nesting of mappings and sequences. PyYAML's composer is recursive, so without a
limit a file of a million ``[`` would crash the interpreter with a RecursionError."""

_MAX_DIAGNOSTICS = 100
"""Past this many problems the file is garbage; listing more would only bury the first ones."""

YamlPath = tuple[str | int, ...]
"""Path of a node from the document root: mapping keys and sequence indices."""

_TAG_PREFIX = "tag:yaml.org,2002:"
_STR_TAG = _TAG_PREFIX + "str"
_INT_TAG = _TAG_PREFIX + "int"
_FLOAT_TAG = _TAG_PREFIX + "float"
_BOOL_TAG = _TAG_PREFIX + "bool"
_NULL_TAG = _TAG_PREFIX + "null"
_MERGE_TAG = _TAG_PREFIX + "merge"
_SEQ_TAG = _TAG_PREFIX + "seq"
_MAP_TAG = _TAG_PREFIX + "map"
# What a scalar of each core tag is, in messages.
_SCALAR_KINDS = {
    _STR_TAG: "a string",
    _INT_TAG: "an integer",
    _FLOAT_TAG: "a number",
    _BOOL_TAG: "a boolean",
    _NULL_TAG: "null",
}

# The YAML 1.2 core schema (https://yaml.org/spec/1.2.2/#103-core-schema). Unlike YAML 1.1 it has
# no yes/no/on/off booleans, no sexagesimal or underscore numbers, no octal `010` and no dates,
# and it does read `1e3` as a float.
_NULL_PATTERN = re.compile(r"^(?:~|null|Null|NULL|)$")
_BOOL_PATTERN = re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$")
_INT_PATTERN = re.compile(r"^(?:[-+]?[0-9]+|0o[0-7]+|0x[0-9a-fA-F]+)$")
_FLOAT_PATTERN = re.compile(
    r"^(?:[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?"
    r"|[-+]?\.(?:inf|Inf|INF)"
    r"|\.(?:nan|NaN|NAN))$"
)
_MERGE_PATTERN = re.compile(r"^<<$")


def _location(file: str, mark: yaml.Mark) -> SourceLocation:
    # PyYAML marks are 0-based; editors and compilers count from 1.
    return SourceLocation(file=file, line=mark.line + 1, column=mark.column + 1)


def _field_path(path: YamlPath) -> str:
    return ".".join(str(part) for part in path)


def _show_tag(tag: str) -> str:
    return "!!" + tag[len(_TAG_PREFIX) :] if tag.startswith(_TAG_PREFIX) else tag


@dataclass
class YamlDocument:
    """A parsed YAML file: its plain Python data and where each value was written.

    Attributes:
        path: The file, as given to :func:`load_yaml_source`.
        data: The root mapping, made only of dict, list, str, int, float, bool and None.
        text: The file's text, as read (the file is read once: it may be a pipe).
    """

    path: Path
    data: dict[str, Any]
    text: str = ""
    _value_locations: dict[YamlPath, SourceLocation] = field(default_factory=dict, repr=False)
    _key_locations: dict[YamlPath, SourceLocation] = field(default_factory=dict, repr=False)

    @property
    def file(self) -> str:
        """The file name as shown in messages."""
        return str(self.path)

    def has(self, loc: Sequence[str | int]) -> bool:
        """Tells whether a node exists at a path.

        Args:
            loc: Mapping keys and sequence indices from the root.

        Returns:
            True if the document has a node at exactly that path.
        """
        return tuple(loc) in self._value_locations

    def location(self, loc: Sequence[str | int], *, prefer_key: bool = False) -> SourceLocation:
        """Finds where the node at a path was written.

        Args:
            loc: Mapping keys and sequence indices from the root, e.g. ``("behaviors", 0, "name")``.
                A path that does not exist (a missing field, a pydantic tag) falls back to its
                nearest existing parent, so there is always an answer.
            prefer_key: For a mapping entry, give the key's position instead of the value's (best
                for "unknown field" messages, which are about the key).

        Returns:
            The 1-based line and column of the node.
        """
        path = tuple(loc)
        if prefer_key and path in self._key_locations:
            return self._key_locations[path]
        while path and path not in self._value_locations:
            path = path[:-1]
        return self._value_locations.get(path, SourceLocation(self.file, 1, 1))


class _AliasPlaceholder(ScalarNode):
    """Stands in for a refused alias so composing can go on and find the remaining problems."""

    def __init__(self, anchor: str, start_mark: yaml.Mark, end_mark: yaml.Mark) -> None:
        super().__init__(_NULL_TAG, "", start_mark, end_mark)
        self.anchor = anchor


def _alias_message(node: _AliasPlaceholder) -> str:
    return f"YAML aliases are not supported (found '*{node.anchor}'); write the value out in full"


class _NestingTooDeepError(Exception):
    def __init__(self, mark: yaml.Mark) -> None:
        super().__init__("nesting too deep")
        self.mark = mark


class _SpecLoader(yaml.SafeLoader):
    """A SafeLoader that resolves YAML 1.2 core scalars and records every node's position.

    Composing (text to node graph) is PyYAML's, with aliases refused and nesting bounded.
    Constructing (node graph to Python data) is done here instead of by SafeConstructor, so that
    each node's position is recorded under its path and all problems are collected rather than
    stopping at the first.
    """

    # A class-level dict of its own, so the YAML 1.1 resolvers that SafeLoader inherits (and
    # that other code using PyYAML relies on) are neither used nor modified.
    yaml_implicit_resolvers: ClassVar[dict[str | None, list[tuple[str, re.Pattern[str]]]]] = {}

    def __init__(self, text: str, file: str) -> None:
        super().__init__(text)
        self.file = file
        self.problems: list[Diagnostic] = []
        self.problems_dropped = 0
        self.value_locations: dict[YamlPath, SourceLocation] = {}
        self.key_locations: dict[YamlPath, SourceLocation] = {}
        self._depth = 0

    def report(self, mark: yaml.Mark | None, path: YamlPath, message: str) -> None:
        """Records a problem, up to a limit.

        Args:
            mark: Where the problem is, if known.
            path: Path of the node concerned.
            message: What is wrong.
        """
        if len(self.problems) >= _MAX_DIAGNOSTICS:
            self.problems_dropped += 1
            return
        location = None if mark is None else _location(self.file, mark)
        self.problems.append(
            Diagnostic(location=location, field=_field_path(path), message=message)
        )

    def compose_node(self, parent: Node | None, index: Any) -> Node | None:
        """Composes one node, refusing aliases and bounding the nesting depth.

        Args:
            parent: The parent node (PyYAML internals).
            index: The key or index in the parent (PyYAML internals).

        Returns:
            The node, or a placeholder for a refused alias.
        """
        if self.check_event(AliasEvent):
            event = self.get_event()
            # Refusing instead of expanding is what defuses "billion laughs" bombs: the node graph
            # never grows beyond the size of the text. The refusal is reported while building,
            # where the path of the alias is known.
            return _AliasPlaceholder(event.anchor, event.start_mark, event.end_mark)
        event = self.peek_event()
        # Aliases are refused, so anchors are never looked up. Forgetting them lets an anchor name
        # be re-used (legal YAML) where PyYAML would stop with a "duplicate anchor" error.
        if getattr(event, "anchor", None) is not None:
            self.anchors.pop(event.anchor, None)
        self._depth += 1
        try:
            if self._depth > MAX_NESTING_DEPTH:
                raise _NestingTooDeepError(event.start_mark)
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def build(self, node: Node, path: YamlPath) -> Any:
        """Converts a node to plain Python data, recording positions and problems.

        Args:
            node: The composed node.
            path: Its path from the root.

        Returns:
            The Python value (None where a problem was found).
        """
        self.value_locations[path] = _location(self.file, node.start_mark)
        if isinstance(node, _AliasPlaceholder):
            self.report(node.start_mark, path, _alias_message(node))
            return None
        if isinstance(node, MappingNode):
            if node.tag != _MAP_TAG:
                self.report(node.start_mark, path, f"unsupported YAML tag '{_show_tag(node.tag)}'")
                return None
            return self._build_mapping(node, path)
        if isinstance(node, SequenceNode):
            if node.tag != _SEQ_TAG:
                self.report(node.start_mark, path, f"unsupported YAML tag '{_show_tag(node.tag)}'")
                return None
            return [self.build(item, (*path, index)) for index, item in enumerate(node.value)]
        return self._build_scalar(cast(ScalarNode, node), path)  # neither a mapping nor a list

    def _build_mapping(self, node: MappingNode, path: YamlPath) -> dict[str, Any]:
        result: dict[str, Any] = {}
        first_key_marks: dict[str, yaml.Mark] = {}
        for key_node, value_node in node.value:
            if isinstance(key_node, _AliasPlaceholder):
                self.report(key_node.start_mark, path, _alias_message(key_node))
                continue
            if key_node.tag == _MERGE_TAG:
                self.report(
                    key_node.start_mark,
                    path,
                    "YAML merge keys ('<<') are not supported; write the entries out in full",
                )
                continue
            if not isinstance(key_node, ScalarNode) or key_node.tag != _STR_TAG:
                self.report(key_node.start_mark, path, self._non_string_key_message(key_node))
                continue
            key = key_node.value
            if key in first_key_marks:
                first = first_key_marks[key]
                self.report(
                    key_node.start_mark,
                    (*path, key),
                    f"duplicate key {quoted(key)} (first defined at line {first.line + 1}, "
                    f"column {first.column + 1})",
                )
                continue
            first_key_marks[key] = key_node.start_mark
            child_path = (*path, key)
            self.key_locations[child_path] = _location(self.file, key_node.start_mark)
            result[key] = self.build(value_node, child_path)
        return result

    def _non_string_key_message(self, key_node: Node) -> str:
        if isinstance(key_node, MappingNode):
            return "mapping keys must be strings, not mappings"
        if isinstance(key_node, SequenceNode):
            return "mapping keys must be strings, not sequences"
        kind = _SCALAR_KINDS.get(key_node.tag, f"tagged '{_show_tag(key_node.tag)}'")
        if key_node.tag == _NULL_TAG and key_node.value == "":
            return "mapping keys must be strings, but this key is empty"
        return (
            f"mapping keys must be strings, but {quoted(key_node.value)} is {kind} "
            f"(quote it to make it a string)"
        )

    def _build_scalar(self, node: ScalarNode, path: YamlPath) -> Any:
        value: str = node.value
        tag = node.tag
        if tag == _STR_TAG:
            return value
        if tag == _NULL_TAG and _NULL_PATTERN.match(value):
            return None
        if tag == _BOOL_TAG and _BOOL_PATTERN.match(value):
            return value.lower() == "true"
        if tag == _INT_TAG and _INT_PATTERN.match(value):
            return self._build_int(node, path)
        if tag == _FLOAT_TAG and _FLOAT_PATTERN.match(value):
            return _parse_float(value)
        if tag in (_NULL_TAG, _BOOL_TAG, _INT_TAG, _FLOAT_TAG):
            # Only reachable with an explicit tag, e.g. `!!int abc` or `!!bool yes`.
            self.report(node.start_mark, path, f"{quoted(value)} is not a valid {_show_tag(tag)}")
            return None
        self.report(node.start_mark, path, f"unsupported YAML tag '{_show_tag(tag)}'")
        return None

    def _build_int(self, node: ScalarNode, path: YamlPath) -> int | None:
        value: str = node.value
        try:
            if value.startswith("0o"):
                return int(value[2:], 8)
            if value.startswith("0x"):
                return int(value[2:], 16)
            return int(value, 10)
        except ValueError:
            # Python refuses to convert integers of more than 4300 digits (a DoS guard).
            self.report(node.start_mark, path, "integer is too large")
            return None


def _parse_float(value: str) -> float:
    lowered = value.lower()
    if lowered.endswith(".inf"):
        return -math.inf if lowered.startswith("-") else math.inf
    if lowered == ".nan":
        return math.nan
    return float(value)


for _tag, _pattern, _first_chars in (
    (_BOOL_TAG, _BOOL_PATTERN, "tTfF"),
    # Integers before floats: the float pattern also matches "12", and the first match wins.
    (_INT_TAG, _INT_PATTERN, "-+0123456789"),
    (_FLOAT_TAG, _FLOAT_PATTERN, "-+.0123456789"),
    (_NULL_TAG, _NULL_PATTERN, ["~", "n", "N", ""]),
    (_MERGE_TAG, _MERGE_PATTERN, "<"),
):
    _SpecLoader.add_implicit_resolver(_tag, _pattern, list(_first_chars))


def _line_and_column(text: str, position: int) -> tuple[int, int]:
    """Converts a character offset into a 1-based line and column."""
    line_start = text.rfind("\n", 0, position) + 1
    return text.count("\n", 0, position) + 1, position - line_start + 1


def _read_bytes(path: Path, file: str) -> bytes:
    def refuse(message: str) -> SpecError:
        return SpecError.single(message, file=file)

    if path.is_dir():
        raise refuse("is a directory, not a YAML file")
    try:
        size = path.stat().st_size
    except FileNotFoundError:
        raise refuse("file not found") from None
    except OSError as error:
        raise refuse(f"cannot read the file ({error.strerror or error})") from None
    try:
        with path.open("rb") as stream:
            # Read one byte past the limit: a special file (pipe, /dev/zero) reports size 0.
            raw = stream.read(MAX_FILE_SIZE + 1)
    except OSError as error:
        raise refuse(f"cannot read the file ({error.strerror or error})") from None
    if len(raw) > MAX_FILE_SIZE:
        # Where the limit falls, so an editor jumps to the first byte past it.
        line_start = raw.rfind(b"\n", 0, MAX_FILE_SIZE) + 1
        column = len(raw[line_start:MAX_FILE_SIZE].decode("utf-8", errors="replace")) + 1
        total = f"{size} bytes" if size > MAX_FILE_SIZE else f"more than {MAX_FILE_SIZE} bytes"
        raise SpecError.single(
            f"file is too large ({total}; the limit is {MAX_FILE_SIZE} bytes, passed here)",
            location=SourceLocation(file, raw.count(b"\n", 0, MAX_FILE_SIZE) + 1, column),
        )
    return raw


def _decode(raw: bytes, file: str) -> str:
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as error:
        line_start = raw.rfind(b"\n", 0, error.start) + 1
        line = raw.count(b"\n", 0, error.start) + 1
        # The bytes before the first bad one are valid UTF-8, so the column counts characters.
        column = len(raw[line_start : error.start].decode("utf-8")) + 1
        raise SpecError.single(
            f"file is not valid UTF-8 (byte 0x{raw[error.start]:02x} at byte offset "
            f"{error.start}); save it with UTF-8 encoding",
            location=SourceLocation(file, line, column),
        ) from None
    # A byte-order mark is legal but invisible; dropping it keeps column numbers as seen.
    return text.removeprefix("\ufeff")


def _describe_root(node: Node | None) -> str:
    if node is None:
        return "an empty document"
    if isinstance(node, SequenceNode):
        return "a list"
    if node.tag == _NULL_TAG:
        return "a single value"
    return _SCALAR_KINDS.get(node.tag, "a single value")


def _syntax_message(error: yaml.MarkedYAMLError) -> str:
    if error.context and error.context.startswith("expected a single document"):
        return "the file must hold a single YAML document, but another one starts here"
    message = f"YAML syntax error: {error.problem or error.context or 'invalid YAML'}"
    if error.problem and error.context:
        context = error.context
        if error.context_mark is not None:
            mark = error.context_mark
            context += f" at line {mark.line + 1}, column {mark.column + 1}"
        message += f" ({context})"
    return message


def load_yaml_source(path: Path) -> YamlDocument:
    """Reads and parses a YAML behavior file, refusing anything unsafe or ambiguous.

    Args:
        path: The file to read.

    Returns:
        The document: its data and the position of each node.

    Raises:
        SpecError: With one diagnostic per problem found: the file is missing, a directory, too
            large, not UTF-8, not valid YAML, empty or not a mapping at the top level; or it uses
            aliases, merge keys, unsupported tags, non-string or duplicate keys.
    """
    path = Path(path)
    file = str(path)
    text = _decode(_read_bytes(path, file), file)
    try:
        loader = _SpecLoader(text, file)
    except yaml.reader.ReaderError as error:
        # Raised for control characters, which the YAML spec forbids even inside strings.
        line, column = _line_and_column(text, error.position)
        raise SpecError.single(
            f"the file contains the control character U+{error.character:04X}, "
            "which YAML does not allow",
            location=SourceLocation(file, line, column),
        ) from None
    try:
        root = _compose(loader)
        data = None if root is None else loader.build(root, ())
    finally:
        loader.dispose()

    if loader.problems_dropped:
        loader.report(None, (), f"{loader.problems_dropped} more problems not shown")
    if loader.problems:
        raise SpecError(file, in_file_order(loader.problems))
    if isinstance(data, dict):
        return YamlDocument(
            path=path,
            data=data,
            text=text,
            _value_locations=loader.value_locations,
            _key_locations=loader.key_locations,
        )
    if data is None and (root is None or isinstance(root, ScalarNode)):
        # No document at all, only comments, or a lone `---` / `~`.
        location = SourceLocation(file, 1, 1) if root is None else _location(file, root.start_mark)
        raise SpecError.single(
            "the file is empty; expected a mapping such as 'name: ...'", location=location
        )
    raise SpecError.single(
        f"the top level of the file must be a mapping (key: value lines), "
        f"not {_describe_root(root)}",
        location=_location(file, root.start_mark) if root is not None else None,
        file=file,
    )


def _compose(loader: _SpecLoader) -> Node | None:
    """Composes the single document, recording a parse failure as a problem.

    Returns:
        The root node; None for an empty document or after a failure (then a problem is
        recorded).
    """
    try:
        return loader.get_single_node()
    except _NestingTooDeepError as error:
        loader.report(
            error.mark, (), f"the file is nested too deeply (more than {MAX_NESTING_DEPTH} levels)"
        )
    except yaml.MarkedYAMLError as error:
        loader.report(error.problem_mark or error.context_mark, (), _syntax_message(error))
    except yaml.YAMLError as error:
        loader.report(None, (), f"YAML error: {error}")
    except RecursionError:
        loader.report(None, (), "the file is nested too deeply")
    return None
