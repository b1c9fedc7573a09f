"""`python -m regendamp.schema`: print docs/columns.md."""

from . import markdown

print(markdown(), end="")
