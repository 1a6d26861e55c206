"""Registries of kinds: the protocol and ground-truth classes a benchmark definition names.

Built-in kinds are the modules of a package (``placebench.protocols``, ``placebench.truth``), one
class each; a separate package adds its own under an entry-point group (``placebench.protocols``,
``placebench.truth``)::

    [placebench.protocols]
    half_pairs = mypackage.halfpairs:HalfPairs

Every class names its ``kind``, the string a definition gives as ``kind:``.
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil
from importlib.metadata import entry_points


class UnknownKindError(KeyError):
    """A kind that no registered class provides."""

    def __str__(self) -> str:
        return str(self.args[0])


class KindRegistry:
    """Classes by kind: every subclass of ``base`` defined in a module of ``package``, then those of
    the entry-point ``group`` (an entry point may not replace a built-in kind)."""

    def __init__(self, *, base: type, package: str, group: str, what: str):
        self.base, self.package, self.group, self.what = base, package, group, what
        self._classes: dict[str, type] | None = None

    def classes(self) -> dict[str, type]:
        if self._classes is None:
            self._classes = self._collect()
        return self._classes

    def get(self, kind: str) -> type:
        classes = self.classes()
        if kind not in classes:
            raise UnknownKindError(f"unknown {self.what} kind {kind!r}; known: {', '.join(classes)}")
        return classes[kind]

    def _collect(self) -> dict[str, type]:
        found: dict[str, type] = {}
        root = importlib.import_module(self.package)
        for info in sorted(pkgutil.iter_modules(root.__path__), key=lambda m: m.name):
            module = importlib.import_module(f"{self.package}.{info.name}")
            for _, cls in inspect.getmembers(module, inspect.isclass):
                if issubclass(cls, self.base) and cls.__module__ == module.__name__ and getattr(cls, "kind", None):
                    found[cls.kind] = cls
        for ep in sorted(entry_points(group=self.group), key=lambda e: e.name):
            cls = ep.load()
            if not (inspect.isclass(cls) and issubclass(cls, self.base)):
                raise TypeError(f"entry point {ep.name!r} ({ep.value}) of {self.group} is not a {self.base.__name__}")
            if cls.kind in found and found[cls.kind] is not cls:
                raise TypeError(f"entry point {ep.name!r} ({ep.value}) redefines the {self.what} kind {cls.kind!r}")
            found[cls.kind] = cls
        return found
