"""The registries of protocol and ground-truth kinds: built-in modules, one class each, and the
classes other packages declare under the ``placebench.protocols`` and ``placebench.truth`` entry points."""

from __future__ import annotations

import sys
import textwrap
from fractions import Fraction

import pytest

from placebench import protocols, truth
from placebench.kinds import KindRegistry, UnknownKindError
from plugin_helpers import install_plugin


def test_the_built_in_kinds_are_one_module_each():
    assert set(protocols.REGISTRY.classes()) == {"season_pairs", "alternate_split"}
    assert set(truth.REGISTRY.classes()) == {"position", "frame_sync", "pairs", "utm"}
    modules = {cls.__module__ for cls in [*protocols.REGISTRY.classes().values(), *truth.REGISTRY.classes().values()]}
    assert len(modules) == 6


def test_an_unknown_kind_names_the_known_ones():
    with pytest.raises(UnknownKindError, match="unknown protocol kind 'bogus'; known: .*season_pairs"):
        protocols.REGISTRY.get("bogus")


def test_the_case_names_of_the_built_in_protocols():
    season = protocols.REGISTRY.get("season_pairs")
    split = protocols.REGISTRY.get("alternate_split")
    assert season.pair_name("summer", "winter") == "summer-winter"
    assert split.pair_name("clip", Fraction(2, 6)) == "clip-o1of3"


def _install(site, module: str, source: str, group: str, entry: str):
    name, _, target = entry.partition(" = ")
    install_plugin(site, module, textwrap.dedent(source), entry_points={group: {name: target}})


@pytest.fixture
def site(tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(tmp_path))
    yield tmp_path
    for name in ("reversepairs", "clashing"):
        sys.modules.pop(name, None)


def test_an_entry_point_adds_a_protocol_kind(site):
    _install(site, "reversepairs", """
        from placebench.protocols import Protocol

        class ReversePairs(Protocol):
            kind = "reverse_pairs"
            properties = {"traversal": {"type": "string"}}
    """, "placebench.protocols", "reverse_pairs = reversepairs:ReversePairs")
    registry = KindRegistry(base=protocols.Protocol, package="placebench.protocols", group="placebench.protocols",
                            what="protocol")
    found = registry.get("reverse_pairs")
    assert found.__module__ == "reversepairs"
    assert set(registry.classes()) == {"season_pairs", "alternate_split", "reverse_pairs"}
    schema = found.schema()
    assert schema["required"] == ["kind"] and set(schema["properties"]) == {"kind", "ranked", "view_sets", "traversal"}


def test_an_entry_point_may_not_replace_a_built_in_kind(site):
    _install(site, "clashing", """
        from placebench.truth import GroundTruthKind

        class Clash(GroundTruthKind):
            kind = "position"
    """, "placebench.truth", "position = clashing:Clash")
    registry = KindRegistry(base=truth.GroundTruthKind, package="placebench.truth", group="placebench.truth",
                            what="ground truth")
    with pytest.raises(TypeError, match="redefines the ground truth kind 'position'"):
        registry.classes()
