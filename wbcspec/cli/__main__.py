"""`python -m wbcspec.cli`: the `wbc` command."""

from wbcspec.cli import app

app()
