"""Tests that need a service or tool the CI machine installs: skip on a user's machine, fail in CI."""

from __future__ import annotations

import os

import pytest


def in_ci() -> bool:
    """True under CI (``CI=true``, as CI services set it)."""
    return os.environ.get("CI", "").strip().lower() == "true"


def skip_unless_ci(reason: str) -> None:
    """Skip with ``reason``; under CI, where ``.ci/run`` installs what is needed, fail instead."""
    if in_ci():
        pytest.fail(f"CI=true but {reason}: .ci/run should have installed it", pytrace=False)
    pytest.skip(reason)
