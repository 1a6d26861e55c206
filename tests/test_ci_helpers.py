"""Under CI a missing tool fails the run; elsewhere it skips."""

import pytest
from ci_helpers import skip_unless_ci


def test_missing_tool_skips_outside_ci(monkeypatch):
    monkeypatch.delenv("CI", raising=False)
    with pytest.raises(pytest.skip.Exception, match="qemu is missing"):
        skip_unless_ci("qemu is missing")


def test_missing_tool_fails_under_ci(monkeypatch):
    monkeypatch.setenv("CI", "true")
    with pytest.raises(pytest.fail.Exception, match="CI=true but qemu is missing"):
        skip_unless_ci("qemu is missing")
