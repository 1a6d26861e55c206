"""Finding adapters: the modules of the ``placebench.algorithms`` package and third-party entry points.

Adding an algorithm means writing one module in ``algorithms/`` (or, for a separate package,
declaring it under the ``placebench.adapters`` entry-point group). Each adapter class lists its
named variants; a variant name is the stable output name used in file paths and reports.
``seq(<variant>)`` runs any single-image descriptor adapter's variant under the sequence search; its output
name is ``seq-<variant>``.
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil
import re
import warnings
from dataclasses import dataclass
from functools import cache
from importlib.metadata import entry_points

from placebench.adapters import DescriptorAdapter, Matcher, NearestSearch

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


#: A variant name becomes a file and folder name: one safe path component.
SAFE_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")


@dataclass(frozen=True)
class Registry:
    """What was found: adapter classes by name, variants by name, and what failed to load."""

    classes: dict[str, type[Matcher]]
    variants: dict[str, tuple[type[Matcher], dict]]
    failures: dict[str, str]


def _module_classes(module_name: str, failures: dict[str, str]) -> list[type[Matcher]]:
    try:
        module = importlib.import_module(module_name)
    except Exception as exc:  # a broken adapter module must not take the others down
        failures[module_name] = f"failed to import: {type(exc).__name__}: {exc}"
        return []
    return _adapter_classes_in(module)


def _entry_point_class(ep, failures: dict[str, str]) -> type[Matcher] | None:
    where = f"entry point {ep.name!r} ({ep.value})"
    try:
        cls = ep.load()
    except Exception as exc:
        failures[where] = f"failed to load: {type(exc).__name__}: {exc}"
        return None
    if not (inspect.isclass(cls) and issubclass(cls, Matcher)):
        failures[where] = "is not a placebench Matcher class"
        return None
    return cls


def _collect(package: str = "placebench.algorithms") -> Registry:
    failures: dict[str, str] = {}
    classes: dict[str, type[Matcher]] = {}
    root = importlib.import_module(package)
    for info in sorted(pkgutil.iter_modules(root.__path__), key=lambda i: i.name):
        for cls in _module_classes(f"{package}.{info.name}", failures):
            classes[cls.name] = cls
    for ep in sorted(entry_points(group=ENTRY_POINT_GROUP), key=lambda e: e.name):
        cls = _entry_point_class(ep, failures)
        if cls is not None:
            classes.setdefault(cls.name, cls)
    table: dict[str, tuple[type[Matcher], dict]] = {}
    for cls in classes.values():
        where = f"{cls.__module__}.{cls.__qualname__}"
        for variant, overrides in cls.variants.items():
            if not (isinstance(variant, str) and SAFE_NAME.match(variant)):
                failures[f"{where} variant {variant!r}"] = (
                    "is not a safe output name (letters, digits, '_', '.' and '-', starting with a letter or "
                    "digit): it becomes a file name, so the variant is left out")
            elif variant in table:
                first = table[variant][0]
                failures[f"{where} variant {variant!r}"] = (
                    f"is already defined by {first.__module__}.{first.__qualname__}; the first definition is kept")
            else:
                table[variant] = (cls, dict(overrides))
    for where, problem in failures.items():
        warnings.warn(f"placebench adapters: {where} {problem}", RuntimeWarning, stacklevel=2)
    return Registry(classes, table, failures)


@cache
def registry() -> Registry:
    """The adapters of the ``placebench.algorithms`` package and of entry points, found once per process."""
    return _collect()


def adapter_classes() -> dict[str, type[Matcher]]:
    """All adapter classes by name: built-in ones from ``placebench.algorithms``, then entry points."""
    return registry().classes


def variants() -> dict[str, tuple[type[Matcher], dict]]:
    """Every variant name -> (adapter class, parameter overrides)."""
    return registry().variants


def load_failures() -> dict[str, str]:
    """Adapter modules, entry points and variants that could not be used, with the reason."""
    return registry().failures


def output_name(spec: str) -> str:
    """The stable output name of an adapter spec: ``seq(sad)`` -> ``seq-sad``, others unchanged."""
    match = _SEQ.match(spec)
    if match:
        return f"seq-{match.group('inner') or match.group('inner2')}"
    return spec


def inner_spec(spec: str) -> str | None:
    """The inner variant of ``seq(<variant>)`` / ``seq-<variant>``; None for any other spec."""
    match = _SEQ.match(spec)
    return (match.group("inner") or match.group("inner2")) if match else None


def make_adapter(spec: str) -> Matcher:
    """Instantiate an adapter from a variant name or ``seq(<variant>)`` / ``seq-<variant>``."""
    match = _SEQ.match(spec)
    if match:
        from placebench.adapters.sequence import SequenceMatcher

        inner = make_adapter(match.group("inner") or match.group("inner2"))
        if not (isinstance(inner, DescriptorAdapter) and isinstance(inner.search, NearestSearch)):
            raise UnknownAdapterError(
                f"seq({inner.name}) needs a single-image (distance) adapter; {inner.name!r} is a matcher"
            )
        return SequenceMatcher(inner)
    table = variants()
    if spec not in table:
        failed = load_failures()
        note = "" if not failed else "; not loaded: " + "; ".join(f"{w} {p}" for w, p in failed.items())
        raise UnknownAdapterError(
            f"unknown adapter {spec!r}; known: {', '.join(sorted(table))} and seq(<distance adapter>){note}")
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
