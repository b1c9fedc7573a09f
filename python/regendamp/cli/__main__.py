"""`python -m regendamp.cli`: the command, as the console script runs it."""

from . import entry

entry()
