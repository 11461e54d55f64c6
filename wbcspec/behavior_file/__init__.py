"""The behavior-file language: YAML loading with source positions, and the pydantic schema."""

# The schema first: `phases` builds on its models and the schema imports it in turn.
from wbcspec.behavior_file import schema as _schema  # noqa: F401
