"""The behavior-file language: YAML loading with source positions, and the pydantic schema."""
