"""Output files written whole or not at all.

An output (a recording, metrics, a plot) is written to a temporary file in its own folder and
moved to its name only once complete, so a reader never sees half of it: not while it is being
written, not after a crash (the temporary file is what is left), and not when two runs write the
same name at once. Without overwriting, the move is an exclusive create: a file that appeared
under the name meanwhile (another run's) is never replaced.
"""

from __future__ import annotations

import errno
import os
import tempfile
from pathlib import Path

__all__ = ["OutputExistsError", "PendingOutput", "numbered_names"]


class OutputExistsError(FileExistsError):
    """The output's name was taken while it was being written (and it may not be replaced)."""


def numbered_names(path: Path):
    """path, then path-1, path-2, … (same folder and suffix)."""
    yield path
    counter = 1
    while True:
        yield path.with_name(f"{path.stem}-{counter}{path.suffix}")
        counter += 1


class PendingOutput:
    """A file being written under a temporary name beside its final one.

    Args:
        final: the name the output gets when complete.
        overwrite: an existing file of that name may be replaced.
        numbered: when the name is taken, take the next free of name-1, name-2, … instead of
            failing (the default outputs under runs/).

    Attributes:
        temporary: where to write meanwhile; its suffix is the final one, so a writer that picks
            the format from the suffix (a plot) writes the right one.
    """

    def __init__(self, final: Path, overwrite: bool = False, numbered: bool = False) -> None:
        self.final = Path(final)
        self.overwrite = overwrite
        self.numbered = numbered
        self.final.parent.mkdir(parents=True, exist_ok=True)
        handle, name = tempfile.mkstemp(
            prefix=f".{self.final.stem}.",
            suffix=f".partial{self.final.suffix}",
            dir=self.final.parent,
        )
        os.close(handle)
        self.temporary = Path(name)
        # mkstemp makes the file private; the output gets the permissions any new file gets.
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(self.temporary, 0o666 & ~umask)

    def commit(self) -> Path:
        """Move the complete file into place; returns the name it got.

        Raises:
            OutputExistsError: the name was taken meanwhile and may not be replaced (the output
                stays at `temporary`).
        """
        if self.overwrite:
            os.replace(self.temporary, self.final)
            return self.final
        for candidate in numbered_names(self.final) if self.numbered else [self.final]:
            if _move_exclusively(self.temporary, candidate):
                return candidate
        raise OutputExistsError(
            errno.EEXIST,
            f"{self.final} was created by another process during the run; this "
            f"run's output is kept at {self.temporary}",
        )

    def discard(self) -> None:
        """Remove the temporary file (the command failed before its output was complete)."""
        self.temporary.unlink(missing_ok=True)


def _move_exclusively(source: Path, target: Path) -> bool:
    """Give ``source`` the name ``target`` unless that name exists; whether it did.

    A hard link is created only if the name is free, atomically; on a file system without
    hard links, the name is reserved by an exclusive create and then replaced by the file.
    """
    try:
        os.link(source, target)
    except FileExistsError:
        return False
    except OSError:
        try:
            os.close(os.open(target, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644))
        except FileExistsError:
            return False
        os.replace(source, target)
        return True
    source.unlink()
    return True
