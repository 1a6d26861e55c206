"""Third-party plug-ins as a user installs them: a module or package in a folder that PYTHONPATH
names, with the entry points of an installed distribution (``NAME-0.1.dist-info``)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path


def install_plugin(site: Path, name: str, source: str, *, entry_points: Mapping[str, Mapping[str, str]],
                   package: bool = False, distribution: str | None = None) -> dict[str, str]:
    """Write ``source`` as module ``name`` of folder ``site`` (``name/__init__.py`` with
    ``package``) and register ``entry_points``, group -> {entry name: ``module:object``}, as
    distribution ``distribution`` (default: ``name``); returns the environment that finds it."""
    site.mkdir(parents=True, exist_ok=True)
    if package:
        (site / name).mkdir()
        (site / name / "__init__.py").write_text(source)
    else:
        (site / f"{name}.py").write_text(source)
    dist = site / f"{name}-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {distribution or name}\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text("".join(
        f"[{group}]\n" + "".join(f"{entry} = {target}\n" for entry, target in entries.items())
        for group, entries in entry_points.items()))
    return {"PYTHONPATH": str(site)}
