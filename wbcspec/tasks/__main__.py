"""`python -m wbcspec.tasks` prints the README's table of behavior types, from the registry."""

from wbcspec.tasks.registry import type_table

print(type_table())
