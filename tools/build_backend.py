"""wbcspec's build backend: scikit-build-core, with an editable install that is a path entry.

Regular wheels (``pip install .``) are scikit-build-core's: CMake compiles the numeric core
(``CMakeLists.txt``, ``src/core/``) into ``wbcspec/_core``. Editable installs
(``pip install -e .``, what ``make`` runs) differ: scikit-build-core's editable modes put an
import finder at the front of ``sys.meta_path`` that resolves ``import wbcspec`` to the
installed checkout whatever comes first on ``sys.path``, so a developer running another
checkout with ``PYTHONPATH=that/checkout`` would import the installed one without noticing.
Here the editable wheel is the regular wheel with the package's files left out: its compiled
module is copied into the checkout's ``wbcspec/`` (next to the Python files, as
``build_ext --inplace`` puts it) and the checkout is added to ``sys.path`` by a ``.pth`` file,
which ``PYTHONPATH`` precedes, as with setuptools' editable installs.
"""

from __future__ import annotations

import base64
import hashlib
import os
import shutil
import tempfile
import zipfile
from pathlib import Path

from scikit_build_core.build import (
    build_sdist,
    build_wheel,
    get_requires_for_build_editable,
    get_requires_for_build_sdist,
    get_requires_for_build_wheel,
    prepare_metadata_for_build_editable,
    prepare_metadata_for_build_wheel,
)

__all__ = [
    "build_editable",
    "build_sdist",
    "build_wheel",
    "get_requires_for_build_editable",
    "get_requires_for_build_sdist",
    "get_requires_for_build_wheel",
    "prepare_metadata_for_build_editable",
    "prepare_metadata_for_build_wheel",
]

PACKAGE = "wbcspec"
CHECKOUT = Path(__file__).resolve().parent.parent
EXTENSION_SUFFIXES = (".so", ".pyd")


def _record_line(name: str, data: bytes) -> str:
    digest = base64.urlsafe_b64encode(hashlib.sha256(data).digest()).rstrip(b"=").decode()
    return f"{name},sha256={digest},{len(data)}"


def build_editable(
    wheel_directory: str,
    config_settings: dict | None = None,
    metadata_directory: str | None = None,
) -> str:
    """PEP 660: the wheel of a path entry to this checkout, its compiled module built in place."""
    with tempfile.TemporaryDirectory() as scratch:
        # The regular wheel's own metadata: the prepared editable metadata is the same project.
        del metadata_directory
        name = build_wheel(scratch, config_settings)
        entries: dict[str, bytes] = {}
        record = f"{PACKAGE}.dist-info/RECORD"
        with zipfile.ZipFile(Path(scratch, name)) as regular:
            for member in regular.infolist():
                path = member.filename
                if path.endswith(".dist-info/RECORD"):
                    record = path
                    continue
                if path.startswith(f"{PACKAGE}/"):
                    if path.endswith(EXTENSION_SUFFIXES):
                        # Replaced by rename, so that a process holding the old module keeps it.
                        target = CHECKOUT / path
                        partial = target.with_name(f".{target.name}.partial")
                        with regular.open(member) as source, partial.open("wb") as copy:
                            shutil.copyfileobj(source, copy)
                        os.replace(partial, target)
                    continue
                entries[path] = regular.read(member)
        entries[f"_{PACKAGE}_editable.pth"] = f"{CHECKOUT}\n".encode()
        lines = [_record_line(path, data) for path, data in entries.items()]
        entries[record] = ("\n".join([*lines, f"{record},,"]) + "\n").encode()
        with zipfile.ZipFile(Path(wheel_directory, name), "w", zipfile.ZIP_DEFLATED) as wheel:
            for path, data in entries.items():
                wheel.writestr(path, data)
    return name
