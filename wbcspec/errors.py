"""User-facing errors of wbcspec and helpers to word them.

Every error a user can trigger with a bad input derives from :class:`WbcError`, so a command-line
front end can catch that one class and print ``str(error)`` without a traceback. Problems found in
a behavior file are reported as a :class:`SpecError` holding one :class:`Diagnostic` per problem,
each printed on one line in the ``FILE:LINE:COL: field.path: message`` format that editors and CI
log viewers turn into clickable links.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Literal

__all__ = [
    "Diagnostic",
    "Severity",
    "SourceLocation",
    "SpecError",
    "WbcError",
    "format_name_list",
    "nearest_names",
    "quoted",
    "unknown_name_message",
]

Severity = Literal["error", "warning"]

# A list of valid names longer than this is cut short: a wall of 200 joint names hides the
# message instead of helping.
_MAX_LISTED_NAMES = 12
# User-provided strings are echoed back in messages; a pasted paragraph must not flood the line.
_MAX_QUOTED_LENGTH = 60


class WbcError(Exception):
    """Base class of every user-facing error raised by wbcspec.

    ``str(error)`` is a one-line, human-readable message (subclasses that collect several problems,
    like :class:`SpecError`, print one line per problem).
    """


@dataclass(frozen=True)
class SourceLocation:
    """A position in a source file.

    Attributes:
        file: The file name as given by the user (not resolved, so messages match what they typed).
        line: 1-based line number.
        column: 1-based column number, counted in characters (not bytes).
    """

    file: str
    line: int
    column: int

    def __str__(self) -> str:
        return f"{self.file}:{self.line}:{self.column}"


@dataclass(frozen=True)
class Diagnostic:
    """One problem found in a behavior file.

    Attributes:
        location: Where the problem is, or ``None`` when no position is known (e.g. a missing file).
        field: Dotted path of the offending field, e.g. ``behaviors.0.weight``; empty for problems
            that concern the whole file.
        message: What is wrong, in one line.
        severity: ``"error"`` makes the file unusable; ``"warning"`` is informative only.

    A diagnostic without a location is shown with the file it belongs to: the `SpecError`
    holding it, or the caller of `format`, names that file.
    """

    location: SourceLocation | None
    field: str
    message: str
    severity: Severity = "error"

    def __str__(self) -> str:
        return self.format()

    def format(self, file: str | None = None) -> str:
        """Formats the diagnostic as one line.

        Args:
            file: File name to show when the diagnostic has no location.

        Returns:
            ``FILE:LINE:COL: field.path: message``, or ``FILE: field.path: message`` when the
            position is unknown (the field part is left out for whole-file problems).
        """
        parts: list[str] = []
        if self.location is not None:
            parts.append(str(self.location))
        elif file is not None:
            parts.append(file)
        if self.field:
            parts.append(self.field)
        parts.append(f"warning: {self.message}" if self.severity == "warning" else self.message)
        # One diagnostic is one line, whatever a user managed to put into a key or value.
        return _single_line(": ".join(parts))


def in_file_order(diagnostics: Iterable[Diagnostic]) -> list[Diagnostic]:
    """The diagnostics by line and column; those without a position last (stable)."""

    def key(diagnostic: Diagnostic) -> tuple[int, int, int]:
        location = diagnostic.location
        return (0, location.line, location.column) if location is not None else (1, 0, 0)

    return sorted(diagnostics, key=key)


class SpecError(WbcError):
    """A behavior file (or its YAML) is invalid.

    Holds every problem found, so a user can fix them all in one go instead of one per run.

    Attributes:
        file: The file concerned, shown for diagnostics that have no location.
        diagnostics: The problems, in file order where positions are known.
    """

    def __init__(self, file: str | None, diagnostics: Iterable[Diagnostic]) -> None:
        """Collects the problems of one file.

        Args:
            file: The file name as given by the user.
            diagnostics: The problems found.
        """
        self.file = file
        self.diagnostics: list[Diagnostic] = list(diagnostics)
        super().__init__(self._lines())

    @classmethod
    def single(
        cls,
        message: str,
        *,
        file: str | None = None,
        location: SourceLocation | None = None,
        field: str = "",
    ) -> SpecError:
        """Builds an error holding a single diagnostic.

        Args:
            message: What is wrong.
            file: File name; defaults to the location's.
            location: Position of the problem, if known.
            field: Dotted field path, if the problem concerns one field.

        Returns:
            The error, ready to be raised.
        """
        if file is None and location is not None:
            file = location.file
        return cls(file, [Diagnostic(location=location, field=field, message=message)])

    @property
    def errors(self) -> list[Diagnostic]:
        """The diagnostics of severity ``"error"``."""
        return [diagnostic for diagnostic in self.diagnostics if diagnostic.severity == "error"]

    @property
    def warnings(self) -> list[Diagnostic]:
        """The diagnostics of severity ``"warning"``."""
        return [diagnostic for diagnostic in self.diagnostics if diagnostic.severity == "warning"]

    def _lines(self) -> str:
        return "\n".join(diagnostic.format(self.file) for diagnostic in self.diagnostics)

    def __str__(self) -> str:
        return self._lines()


def _single_line(text: str) -> str:
    return text.replace("\r", "\\r").replace("\n", "\\n")


def quoted(text: str, max_length: int = _MAX_QUOTED_LENGTH) -> str:
    """Quotes a user-provided string for a message, keeping the message on one line.

    Args:
        text: The string to quote.
        max_length: Longer strings are cut and end with '…'.

    Returns:
        ``'text'``, with control characters escaped and long text shortened.
    """
    if len(text) > max_length:
        text = text[: max_length - 1] + "…"
    if text.isprintable():
        return f"'{text}'"
    # repr() escapes newlines and other control characters; strip its own quotes to keep ours.
    return "'" + repr(text)[1:-1] + "'"


def nearest_names(name: str, choices: Iterable[str], n: int = 3) -> list[str]:
    """Finds the valid names closest to a misspelled one.

    Matching ignores case, so ``Left_Hand`` finds ``left_hand``.

    Args:
        name: The name the user wrote.
        choices: The valid names.
        n: At most this many suggestions are returned.

    Returns:
        Up to ``n`` valid names, best match first; empty when nothing is close.
    """
    originals: dict[str, str] = {}
    for choice in choices:
        originals.setdefault(choice.lower(), choice)
    matches = difflib.get_close_matches(name.lower(), list(originals), n=n, cutoff=0.6)
    return [originals[match] for match in matches]


def _or_list(names: Sequence[str]) -> str:
    quoted_names = [quoted(name) for name in names]
    if len(quoted_names) == 1:
        return quoted_names[0]
    return ", ".join(quoted_names[:-1]) + " or " + quoted_names[-1]


def format_name_list(names: Sequence[str], limit: int = _MAX_LISTED_NAMES) -> str:
    """Lists names separated by commas, cutting a long list short.

    Args:
        names: The names, in the order to show them.
        limit: At most this many names are shown.

    Returns:
        E.g. ``a, b, c`` or ``a, b, …, l, … (30 more)``.
    """
    if len(names) <= limit:
        return ", ".join(names)
    return ", ".join(names[:limit]) + f", … ({len(names) - limit} more)"


def unknown_name_message(kind: str, name: str, choices: Iterable[str]) -> str:
    """Words the message for a name that is not one of the valid ones.

    Args:
        kind: What the name designates, e.g. ``"frame"`` or ``"field"``.
        name: The name the user wrote.
        choices: The valid names.

    Returns:
        E.g. ``unknown frame 'left_hnd' (did you mean 'left_hand'?)`` or, when no valid name is
        close, ``unknown frame 'x' (valid: a, b, c)``.
    """
    unique_choices = list(dict.fromkeys(choices))
    suggestions = nearest_names(name, unique_choices)
    if suggestions:
        return f"unknown {kind} {quoted(name)} (did you mean {_or_list(suggestions)}?)"
    if not unique_choices:
        return f"unknown {kind} {quoted(name)} (none are defined)"
    return f"unknown {kind} {quoted(name)} (valid: {format_name_list(unique_choices)})"
