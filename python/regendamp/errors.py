"""Exception hierarchy. Every error regendamp raises on purpose derives from `RegenError`;
classes for bad input also derive from `ValueError`, so generic handlers still work."""

from __future__ import annotations


class RegenError(Exception):
    """Root of regendamp's exceptions."""


class InvalidParameter(RegenError, ValueError):
    """A parameter is out of its physical or numerical range."""


class InvalidInput(RegenError, ValueError):
    """Inputs are inconsistent (lengths, combinations, files)."""


class NonFiniteError(RegenError, ArithmeticError):
    """A computation produced NaN or infinity where a finite value was needed."""


class Cancelled(RegenError):
    """A long run was interrupted; finished work was kept."""


class ConfigError(RegenError, ValueError):
    """An experiment file is malformed or holds unknown keys."""
