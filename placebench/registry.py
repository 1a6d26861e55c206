"""Finding adapters: the modules of the ``algorithms`` package and third-party entry points.

Adding an algorithm means writing one module in ``algorithms/`` (or, for a separate package,
declaring it under the ``placebench.adapters`` entry-point group). Each adapter class lists its
named variants; a variant name is the stable output name used in file paths and reports.
``seq(<variant>)`` runs any distance adapter's variant under the sequence search; its output
name is ``seq-<variant>``.
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil
import re
from functools import cache
from importlib.metadata import entry_points

from placebench.adapters import DistanceAdapter, Matcher

ENTRY_POINT_GROUP = "placebench.adapters"
_SEQ = re.compile(r"^seq\((?P<inner>[A-Za-z0-9_.-]+)\)$|^seq-(?P<inner2>[A-Za-z0-9_.-]+)$")


class UnknownAdapterError(KeyError):
    """An adapter or variant name that no registered adapter provides."""

    def __str__(self) -> str:
        return str(self.args[0])


def _adapter_classes_in(module) -> list[type[Matcher]]:
    return [
        obj
        for _, obj in inspect.getmembers(module, inspect.isclass)
        if issubclass(obj, Matcher) and not inspect.isabstract(obj) and obj.__module__ == module.__name__
    ]


@cache
def adapter_classes() -> dict[str, type[Matcher]]:
    """All adapter classes by name: built-in ones from ``algorithms``, then entry points."""
    import algorithms

    found: dict[str, type[Matcher]] = {}
    for info in sorted(pkgutil.iter_modules(algorithms.__path__), key=lambda i: i.name):
        module = importlib.import_module(f"algorithms.{info.name}")
        for cls in _adapter_classes_in(module):
            found[cls.name] = cls
    for ep in sorted(entry_points(group=ENTRY_POINT_GROUP), key=lambda e: e.name):
        cls = ep.load()
        if not (inspect.isclass(cls) and issubclass(cls, Matcher)):
            raise TypeError(f"entry point {ep.name!r} ({ep.value}) is not a placebench Matcher class")
        found.setdefault(cls.name, cls)
    return found


@cache
def variants() -> dict[str, tuple[type[Matcher], dict]]:
    """Every variant name -> (adapter class, parameter overrides)."""
    table: dict[str, tuple[type[Matcher], dict]] = {}
    for cls in adapter_classes().values():
        for variant, overrides in cls.variants.items():
            if variant in table:
                raise ValueError(f"variant name {variant!r} is defined twice")
            table[variant] = (cls, dict(overrides))
    return table


def output_name(spec: str) -> str:
    """The stable output name of an adapter spec: ``seq(sad)`` -> ``seq-sad``, others unchanged."""
    match = _SEQ.match(spec)
    if match:
        return f"seq-{match.group('inner') or match.group('inner2')}"
    return spec


def make_adapter(spec: str) -> Matcher:
    """Instantiate an adapter from a variant name or ``seq(<variant>)`` / ``seq-<variant>``."""
    match = _SEQ.match(spec)
    if match:
        from placebench.sequence import SequenceMatcher

        inner = make_adapter(match.group("inner") or match.group("inner2"))
        if not isinstance(inner, DistanceAdapter):
            raise UnknownAdapterError(
                f"seq({inner.name}) needs a single-image (distance) adapter; {inner.name!r} is a matcher"
            )
        return SequenceMatcher(inner)
    table = variants()
    if spec not in table:
        raise UnknownAdapterError(f"unknown adapter {spec!r}; known: {', '.join(sorted(table))} and seq(<distance adapter>)")
    cls, overrides = table[spec]
    return cls(**overrides)


def display_label(spec: str) -> str:
    """A label that tells variants apart: ``SeqSLAM``, ``SeqSLAM (seqslam-ds20)``, ``seq(HOG)``."""
    match = _SEQ.match(spec)
    if match:
        return f"seq({display_label(match.group('inner') or match.group('inner2'))})"
    adapter = make_adapter(spec)
    return adapter.label if spec == adapter.name else f"{adapter.label} ({spec})"


def is_known(spec: str) -> bool:
    """True if ``spec`` names a registered variant or a valid ``seq(...)`` wrapper."""
    try:
        make_adapter(spec)
    except UnknownAdapterError:
        return False
    return True
