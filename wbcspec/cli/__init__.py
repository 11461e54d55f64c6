"""The `wbc` command line: the one place where errors become messages and exit codes.

`app` (the Typer application, `wbc` in ``pyproject.toml``) is in `wbcspec.cli.app`; each module
beside it adds its commands: `robots` (robots, inspect), `checks` (check, schema), `runs` (run,
compare controllers, plot), `viewing` (view, bench), `sweeps` (sweep); `outputs` writes what they
produce.
"""

import os

# The controller works on matrices of a few dozen rows, where BLAS threads only add overhead;
# set before anything imports numpy.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from wbcspec.cli import checks, robots, runs, sweeps, viewing
from wbcspec.cli.app import app

__all__ = ["app", "checks", "robots", "runs", "sweeps", "viewing"]
