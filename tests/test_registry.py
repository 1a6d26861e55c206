"""The adapter registry: a module of the adapters' folder that fails to import is named and left
out, the others stay usable; variant names must be safe file names."""

from __future__ import annotations

import sys
import textwrap

import pytest

from placebench.adapters.registry import _collect

GOOD = textwrap.dedent('''
    from dataclasses import dataclass
    import numpy as np
    from placebench.adapters import DistanceAdapter

    @dataclass(frozen=True)
    class P:
        pass

    class Good(DistanceAdapter):
        name, label, Params = "good", "Good", P
        variants = {"good": {}, "good.v2": {}, "..": {}, "a/b": {}}

        def distance_matrix(self, db, query):
            return np.zeros((len(db), len(query)), np.float32)
''')


def test_a_broken_module_is_named_and_the_others_load(tmp_path, monkeypatch):
    package = tmp_path / "fakealgos"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "good.py").write_text(GOOD)
    (package / "broken.py").write_text("import a_module_that_does_not_exist\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.warns(RuntimeWarning) as caught:
        found = _collect("fakealgos")
    assert "good" in found.classes and {"good", "good.v2"} <= set(found.variants)
    assert ".." not in found.variants and "a/b" not in found.variants
    assert "No module named 'a_module_that_does_not_exist'" in found.failures["fakealgos.broken"]
    assert any("not a safe output name" in problem for where, problem in found.failures.items() if "'a/b'" in where)
    assert any("fakealgos.broken failed to import" in str(w.message) for w in caught)
    for name in [n for n in sys.modules if n.startswith("fakealgos")]:
        monkeypatch.delitem(sys.modules, name)
