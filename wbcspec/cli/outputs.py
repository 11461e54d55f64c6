"""The files a command writes: checked before a run, written whole at its end (`wbcspec.outputs`)."""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import overload

from wbcspec.cli.app import fail
from wbcspec.outputs import OutputExistsError, PendingOutput


def fresh_path(path: Path) -> Path:
    """The path, or path-1, path-2, … so that no earlier run's file is overwritten."""
    if not path.exists():
        return path
    counter = 1
    while True:
        candidate = path.with_name(f"{path.stem}-{counter}{path.suffix}")
        if not candidate.exists():
            return candidate
        counter += 1


def check_outputs(outputs: dict[str, Path | None], overwrite: bool, source: Path) -> None:
    """Check that the output files can be written before minutes of simulation are spent.

    Args:
        outputs: option name -> file (None when the option is not given).
        overwrite: existing files may be replaced.
        source: the behavior file, which no output may be, even with --overwrite.

    Raises:
        typer.Exit: a file is the behavior file or another output, exists (without
            --overwrite), is a directory, or cannot be written.
    """
    given = [(option, path) for option, path in outputs.items() if path is not None]
    # Refusals first, so that a refused command leaves no folder behind.
    taken = {_identity(source): "the behavior file"}
    for option, path in given:
        other = taken.setdefault(_identity(path), f"the file of {option}")
        if other != f"the file of {option}":
            raise fail(f"error: {option} {path} is {other}; give another file name", 2)
        if path.is_dir():
            raise fail(f"error: {option} {path} is a directory; give a file name", 2)
        if path.exists() and not overwrite:
            raise fail(f"error: {path} exists; choose another {option} or pass --overwrite", 2)
    for option, path in given:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            if path.exists():
                # Opening for append is the one test that holds everywhere (a read-only mount,
                # /proc, a permission the process lacks) and leaves an existing file as it was.
                with path.open("ab"):
                    pass
            else:
                # A free name is not touched (another run may be taking it at this moment): a
                # file of our own beside it shows that the folder takes new files.
                handle, probe = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
                os.close(handle)
                os.unlink(probe)
        except OSError as error:
            raise fail(f"error: cannot write {option} {path}: {error.strerror}") from None


def _identity(path: Path) -> tuple:
    """What tells two paths apart: the file itself where it exists (links, other spellings)."""
    try:
        status = path.stat()
    except OSError:
        return ("path", str(path.resolve()))
    return ("file", status.st_dev, status.st_ino)


@overload
def pending_output(path: Path, overwrite: bool, numbered: bool = False) -> PendingOutput: ...
@overload
def pending_output(path: None, overwrite: bool, numbered: bool = False) -> None: ...
def pending_output(
    path: Path | None, overwrite: bool, numbered: bool = False
) -> PendingOutput | None:
    if path is None:
        return None
    try:
        return PendingOutput(path, overwrite, numbered)
    except OSError as error:
        raise fail(f"error: cannot write {path}: {error.strerror}") from None


def commit_output(pending: PendingOutput | None) -> Path | None:
    """Move a complete output into place; the name it got."""
    if pending is None:
        return None
    try:
        return pending.commit()
    except OutputExistsError as error:
        raise fail(f"error: {error.strerror}") from None
    except OSError as error:
        pending.discard()
        raise fail(f"error: cannot write {pending.final}: {error.strerror}") from None


@contextlib.contextmanager
def recorded_into(pending: PendingOutput | None, recording) -> Iterator[None]:
    """The simulations that write `recording` into `pending`'s temporary file: on any exception
    (Ctrl-C included) the temporary file is discarded, and the recording is closed either way."""
    try:
        yield
    except BaseException:
        if pending is not None:
            pending.discard()
        raise
    finally:
        if recording is not None:
            recording.close()
