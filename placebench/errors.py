"""The one error type for bad input: it always names the offending file."""

from __future__ import annotations

from pathlib import Path


class InputError(Exception):
    """Bad input data or configuration.

    The message always starts with the path of the offending file (or configuration entry),
    followed by what is wrong with it, so that a user can find and fix it.
    """

    def __init__(self, path: str | Path, problem: str):
        self.path = str(path)
        self.problem = problem
        super().__init__(f"{self.path}: {problem}")


class AdapterError(Exception):
    """An adapter failed or returned something that breaks its contract; the message names the
    adapter and, where known, the case and the view."""
