"""The alternate-frame split of Garforth and Webb (2020): one traversal split into database and query.

Database = frames ``k * step``, query = frames ``k * step + offset``; a query's true match is the
database frame of the same k (within ``tolerance_frames`` of k). Cases are named
``{traversal}-o{numerator}of{denominator}`` after their offset, a fraction of the step.
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np

from placebench.errors import InputError
from placebench.protocols import Protocol


class AlternateSplit(Protocol):
    kind = "alternate_split"
    properties = {
        "traversal": {"type": "string"},
        "fps": {
            "description": "`native`: every source frame, split by source frame number (Garforth and Webb's "
                           "split); a number: frames resampled to that rate by FFmpeg, split by position",
            "oneOf": [{"type": "number", "exclusiveMinimum": 0}, {"const": "native"}],
        },
        "step_s": {"type": "number", "exclusiveMinimum": 0,
                   "description": "the step in seconds; it must be a whole number of frames at the rate"},
        "step_frames": {"type": "integer", "minimum": 2, "description": "the step in frames"},
        "offsets": {"type": "array", "minItems": 1, "items": {"type": "string", "pattern": "^[0-9]+/[0-9]+$"}},
        "tolerance_frames": {"type": "integer", "minimum": 0},
    }
    required = ("traversal", "fps", "offsets")
    constraints = {"oneOf": [{"required": ["step_s"]}, {"required": ["step_frames"]}]}

    @staticmethod
    def pair_name(traversal: str, offset: Fraction) -> str:
        return f"{traversal}-o{offset.numerator}of{offset.denominator}"

    def cases(self, bench) -> list:
        from placebench.protocols.benchmark import Case, rate_token

        spec = self.spec
        return [Case(self.name, self.pair_name(spec["traversal"], Fraction(text)), self.kind, spec["traversal"],
                     spec["traversal"], rate_token(spec["fps"]), offset=Fraction(text),
                     step_s=float(spec["step_s"]) if "step_s" in spec else None,
                     tolerance_frames=int(spec.get("tolerance_frames", 0)),
                     step_frames=int(spec["step_frames"]) if "step_frames" in spec else None)
                for text in spec["offsets"]]

    def check(self, bench, *, source) -> None:
        traversal = bench.traversals.get(self.spec["traversal"])
        if traversal is not None and "video" not in traversal:
            raise InputError(source, f"protocol {self.name!r}: the alternate-frame split needs a video traversal")

    def without(self, absent):
        return None if self.spec["traversal"] in absent else self.spec

    def inputs(self, bench, case, *, data_dir, frames, positions):
        return {"db_frames": frames(case.db_traversal), "query_frames": frames(case.query_traversal)}

    def frames_seen(self, bench, case):
        """Frames k*step and k*step + offset: by source frame number at the native rate, by
        position at a resampled one; None (every frame) where the step is given in seconds at the
        native rate, whose frame rate is known only from the video."""
        from placebench.adapters.features import FrameSelection
        from placebench.protocols.benchmark import fps_of
        from placebench.protocols.cases import frames_of_fraction

        fps = fps_of(case.rate)
        if case.step_frames is None and fps is None:
            return None
        step = alternate_step(case, rate=fps, source=bench.source)
        offset = frames_of_fraction(step, case.offset, source=bench.source)
        return FrameSelection(step, tuple(sorted({0, offset % step})), "frame" if fps is None else "position")

    def build(self, bench, case, inputs):
        from placebench.data.frametable import read_frame_table

        return split_case(case, read_frame_table(inputs["db_frames"]), source=bench.source)

    def describe(self, bench) -> str:
        spec = self.spec
        rate = ("its native rate (every source frame, by source frame number)" if spec["fps"] == "native"
                else f"{spec['fps']:g} fps (frames resampled by FFmpeg)")
        step = f"{spec['step_frames']} frames" if "step_frames" in spec else f"{spec['step_s']:g} s"
        return (f"Alternate-frame split of the {spec['traversal']} traversal at {rate}: database = frames at "
                f"k·step, query = frames at k·step + offset, step = {step}, offsets as fractions of the "
                "step. Correct, by Garforth and Webb's criterion (N = 1, D = 2): the match lies within 2 database "
                "positions of the query's own k.")

    def report_table(self, bench, metrics, *, intervals, interval_note):
        """Percentage of queries correct by Garforth and Webb's criterion (top-1 within D = 2 of the
        same k) per offset (rows adapters, columns offsets), full images."""
        from placebench.protocols.views import FULL
        from placebench.reporting.report import per_pair_table

        offsets = {case.pair: case.offset for case in self.cases(bench)}
        table = per_pair_table(metrics, protocol=self.name, view=FULL, metric="top1_within_2",
                               column_of=lambda pair: str(offsets[pair]), sort_key=lambda pair: offsets[pair],
                               intervals=intervals)
        return (f"Protocol {self.name}: percentage correct per offset", f"{self.describe(bench)} {interval_note}",
                table, True)


def split_case(case, table, *, source):
    """Database = frames k*step, query = frames k*step + offset. At the native rate these are source
    frame numbers (every decoded frame is in the table); at a resampled rate, positions in the table."""
    from placebench.protocols.benchmark import fps_of
    from placebench.protocols.cases import CaseData, alternate_split_positions, frames_of_fraction
    from placebench.truth.groundtruth import by_frame_sync, from_pairs

    fps = fps_of(case.rate)
    rate = fps if fps is not None else table.recipe.get("source_fps")
    step = alternate_step(case, rate=rate, source=source)
    offset = frames_of_fraction(step, case.offset, source=source)
    if fps is None:
        db_pos, query_pos = _split_by_frame_number(table.frame_index, step=step, offset=offset, source=source)
    else:
        db_pos, query_pos = alternate_split_positions(len(table), step=step, offset=offset)
    if len(db_pos) == 0:
        raise InputError(source, f"traversal {case.db_traversal!r} is too short for a {step}-frame step")
    k = np.arange(len(db_pos), dtype=np.int64)
    same_k = by_frame_sync(k, k, tolerance_frames=case.tolerance_frames)
    gt = from_pairs(same_k.query_pos, same_k.db_pos, n_db=len(k), n_query=len(k), kind="alternate_split",
                    reference_db=same_k.reference_db,
                    tolerance={"rule": "same k", "k_within": case.tolerance_frames, "step_frames": step,
                               "offset_frames": offset, "fps": fps if fps is not None else "native",
                               "source_fps": rate})
    return CaseData(table.select(db_pos), table.select(query_pos), gt)


def alternate_step(case, *, rate: float | None, source) -> int:
    """The split's step in frames: ``step_frames``, or ``step_s`` times the frame rate when that is a
    whole number of frames (to 1e-6 frame); otherwise an error naming ``source``."""
    if case.step_frames is not None:
        return int(case.step_frames)
    if rate is None:
        raise InputError(source, "the video's frame rate is unknown, so step_s cannot be converted: give step_frames")
    frames = case.step_s * rate
    if abs(frames - round(frames)) > 1e-6 or round(frames) < 2:
        raise InputError(source, f"protocol {case.protocol!r}: step_s {case.step_s:g} s at {rate:g} fps is "
                                 f"{frames:g} frames, not a whole number; give step_frames instead")
    return int(round(frames))


def _split_by_frame_number(frame_index: np.ndarray, *, step: int, offset: int, source) -> tuple[np.ndarray, np.ndarray]:
    """Table positions of source frames k*step (database) and k*step + offset (query), for every k
    where both exist; an error if a source frame between them is missing."""
    from placebench.protocols.cases import alternate_split_positions

    frame_index = np.asarray(frame_index, dtype=np.int64)
    if len(frame_index) and not np.array_equal(frame_index, np.arange(frame_index[0], frame_index[0] + len(frame_index))):
        raise InputError(source, "frames at the native rate must be consecutive source frames")
    first = int(frame_index[0]) if len(frame_index) else 0
    db_pos, query_pos = alternate_split_positions(len(frame_index) + first, step=step, offset=offset)
    keep = db_pos >= first
    return db_pos[keep] - first, query_pos[keep] - first
