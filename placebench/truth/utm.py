"""Ground truth from UTM-named images (``@UTM_east@UTM_north@zone@letter@...@.jpg``), true within a radius."""

from __future__ import annotations

from placebench.errors import InputError
from placebench.truth import GroundTruthKind


class UTMNames(GroundTruthKind):
    kind = "utm"
    properties = {
        "radius_m": {"type": "number", "exclusiveMinimum": 0, "description": "the hard radius (default 25)"},
        "soft_radius_m": {"type": "number", "exclusiveMinimum": 0, "description": "the soft radius"},
    }
    hard_key, soft_key = "radius_m", "soft_radius_m"

    def with_defaults(self, traversals):
        from placebench.data.readers.utm import RADIUS_M

        # UTM-named images carry no frame number: they are taken in file-name order
        return ({"radius_m": RADIUS_M, **self.spec},
                {name: {"order": "name", **spec} for name, spec in traversals.items()})

    def check(self, bench, *, source) -> None:
        videos = [name for name, spec in bench.traversals.items() if "images" not in spec]
        if videos:
            raise InputError(source, f"ground_truth of kind 'utm' reads UTM-named images; traversal(s) "
                                     f"{', '.join(videos)} are not image folders")

    def pair_inputs(self, bench, case, *, data_dir, positions):
        return {side: str(data_dir / bench.traversals[traversal]["images"])
                for side, traversal in (("db_images", case.db_traversal), ("query_images", case.query_traversal))}

    def pair_truth(self, bench, db, query, inputs):
        from placebench.truth.softtruth import position_hard_soft

        db_xy, query_xy = _utm_xy(bench, (inputs.get("db_images"), inputs.get("query_images")), tables=(db, query))
        truth = position_hard_soft(db_xy, query_xy, radius_m=float(self.spec["radius_m"]),
                                   soft_radius_m=self.spec.get("soft_radius_m"))
        return db, truth.hard, truth.soft

    def describe(self) -> str:
        return (f"a database image is a true match of a query image when the UTM positions in their names lie "
                f"within {self.spec['radius_m']:g} m")

    def describe_soft(self) -> str:
        return f"positions within {self.spec['soft_radius_m']:g} m"


def _utm_xy(bench, images, *, tables):
    """UTM (east, north) of the database and query frames, from their folders' image names."""
    from placebench.data.readers.utm import utm_positions

    found = []
    for folder, table, name in zip(images, tables, ("database", "query"), strict=True):
        if folder is None:
            raise InputError(bench.source, f"ground truth of kind 'utm' needs the {name} image folder")
        xy, zone = utm_positions(folder, order=table.recipe.get("order", "name"))
        if len(xy) != len(table):
            raise InputError(folder, f"has {len(xy)} UTM-named images, its frame table {len(table)} frames")
        found.append((xy, zone))
    (db_xy, db_zone), (query_xy, query_zone) = found
    if db_zone != query_zone:
        raise InputError(images[1], f"images are in UTM zone {query_zone}, the database's ({images[0]}) in "
                                    f"{db_zone}; distances across zones are not in metres")
    return db_xy, query_xy
