"""Example matches as pictures (Garforth and Webb 2020, Figs 6-7): for a few queries of a case, the
query frame, the database frame the adapter matched and the true database frame, side by side.

The queries are chosen from the ground truth, deterministically: among the queries that have a
true match (truth known, at least one correct database frame), those whose top-1 match on the
full images is correct and those whose match is wrong (or absent). Half of the picture's rows
are correct ones and half wrong (the extra one correct), a group short of queries leaving its
rows to the other; within a group of ``L`` queries in query order, the ``i``-th of ``n`` picks is
the one at position ``floor((i + 1/2) * L / n)``, evenly spaced along the route. The true frame
is the ground truth's reference match (the frame-synchronised counterpart or the nearest frame
by position), or, for ground truth that names none, the true match nearest in database order to
the matched frame.

The frames are drawn from the traversals' frame tables (the largest input the benchmark's
adapters declare, :func:`example_input`), found by frame index from the case sides' tables.
A case with fewer such queries than asked shows those it has, and says so; a case with none, or
an adapter that could not match the full images, gets a picture that says so instead of any frame.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from placebench.errors import InputError

#: The folder of the pictures in a benchmark's report folder.
EXAMPLES_FOLDER = "examples"


@dataclass(frozen=True)
class Example:
    """One row of a picture: positions in the case's query and database sides (``matched`` -1: no
    match), the match's score and whether it is a correct match."""

    query: int
    matched: int
    true: int
    score: float
    correct: bool


def choose_examples(truth, matches, *, queries: int) -> list[Example]:
    """The example queries of a case (module docstring): correct ones first, then wrong ones, each
    in query order; fewer than ``queries`` where the case has fewer queries with a true match.

    Parameters
    ----------
    truth : :class:`placebench.truth.groundtruth.GroundTruth` of the case.
    matches : :class:`placebench.adapters.Matches` of the adapter on the full images, one per query.
    queries : how many rows to choose, at least 1.
    """
    if queries < 1:
        raise ValueError(f"queries must be at least 1, got {queries}")
    matched = np.asarray(matches.matched_db_index, np.int64)
    candidates = np.flatnonzero(truth.has_true_match() & truth.known())
    correct = truth.is_correct(candidates, matched[candidates])
    right, wrong = candidates[correct], candidates[~correct]
    n_right = min(len(right), max(queries - len(wrong), (queries + 1) // 2))
    n_wrong = min(len(wrong), queries - n_right)
    picked = [*_evenly(right, n_right), *_evenly(wrong, n_wrong)]
    return [Example(int(q), int(matched[q]), _true_frame(truth, q, matched[q]), float(matches.score[q]),
                    bool(truth.is_correct(np.array([q]), matched[[q]])[0])) for q in picked]


def _evenly(group: np.ndarray, n: int) -> np.ndarray:
    return group[((np.arange(n) + 0.5) * len(group) / n).astype(np.int64)] if n else group[:0]


def _true_frame(truth, query: int, matched: int) -> int:
    if truth.reference_db[query] >= 0:
        return int(truth.reference_db[query])
    true = truth.db_pos[truth.query_pos == query]
    return int(true[np.argmin(np.abs(true - max(matched, 0)))])


def example_input(bench) -> str | None:
    """The input the pictures show (:class:`placebench.adapters.Input`'s file-name token): the
    largest one that an adapter of ``bench`` with a describe stage declares, colour before grey
    at the same size; None for the benchmark's own frames (when no declared input is larger)."""
    from placebench.adapters import Input
    from placebench.adapters.features import describer_spec
    from placebench.adapters.registry import make_adapter
    from placebench.adapters.tiles import is_tiled

    frames = (bench.frames["width"], bench.frames["height"])
    best, best_key = None, (frames[0] * frames[1], False)
    for spec in bench.adapters:
        adapter = make_adapter(describer_spec(spec))
        declared = getattr(adapter, "input", None)
        if not (is_tiled(adapter) and isinstance(declared, Input)):
            continue
        width, height = declared.size(frames)
        key = (width * height, declared.colour)
        if declared.name(frames) is not None and key > best_key:
            best, best_key = declared.name(frames), key
    return best


def example_pictures(bench) -> list[dict]:
    """The pictures of ``bench``'s ``examples``: one per case of its ranked protocol and per adapter
    it names, each ``{"protocol", "pair", "adapter", "spec", "label", "path"}``, ``path`` relative to
    the benchmark's report folder; [] without ``examples``."""
    from placebench.adapters.registry import display_label, output_name

    if not bench.examples:
        return []
    protocol = bench.ranked_protocol()
    return [{"protocol": protocol, "pair": case.pair, "adapter": output_name(spec), "spec": spec,
             "label": display_label(spec),
             "path": f"{EXAMPLES_FOLDER}/{protocol}/{case.pair}/{output_name(spec)}.png"}
            for case in bench.cases() if case.protocol == protocol for spec in bench.examples["adapters"]]


def _frames_by_index(side: str | Path, traversal) -> np.ndarray:
    """Rows of the traversal frame table ``traversal`` holding the frames of the case side ``side``."""
    from placebench.adapters.features import frame_indices, positions_of

    index = traversal.frame_index
    return positions_of(index, frame_indices(side), source=side, target=traversal.recipe.get("source", "frames"))


def example_panels(examples: list[Example], *, db: str | Path, query: str | Path, frames) -> list[dict]:
    """The images and frame indices of each example: ``{"query", "matched", "true"}`` -> (image or
    None where there is no match, frame index or None), from the frame tables ``frames`` (database
    traversal, query traversal) and the case sides' frame tables ``db`` and ``query``."""
    db_rows, query_rows = _frames_by_index(db, frames[0]), _frames_by_index(query, frames[1])
    panels = []
    for example in examples:
        panel = {"query": (frames[1].images[query_rows[example.query]],
                           int(frames[1].frame_index[query_rows[example.query]]))}
        for name, position in (("matched", example.matched), ("true", example.true)):
            row = db_rows[position] if position >= 0 else None
            panel[name] = (None, None) if row is None else (frames[0].images[row], int(frames[0].frame_index[row]))
        panels.append(panel)
    return panels


def example_figure(spec: str, *, db: str | Path, query: str | Path, gt: str | Path, matches: str | Path,
                   frames: tuple[str | Path, str | Path], queries: int, out: str | Path, title: str) -> None:
    """Draw the example matches of variant ``spec`` on one case to the PNG ``out`` (atomically).

    ``db``, ``query`` and ``gt`` are the case's sides and ground truth, ``matches`` the adapter's
    matches on the full images, ``frames`` the frame tables of the case's database and query
    traversals that the pictures show.
    """
    from placebench.adapters import DescriptorAdapter, NearestSearch
    from placebench.adapters.registry import make_adapter
    from placebench.data.frametable import read_frame_table
    from placebench.pipeline import NOT_RUN, read_matches, read_table_metadata
    from placebench.truth.groundtruth import read_ground_truth

    truth = read_ground_truth(gt)
    not_run = read_table_metadata(matches).get(NOT_RUN)
    if not_run:
        _draw([], [], title=title, note=f"not run on the full images: {not_run}", score="", out=out)
        return
    found = read_matches(matches)
    if len(found.matched_db_index) != truth.n_query:
        raise InputError(matches, f"holds {len(found.matched_db_index)} matches, the case has {truth.n_query} queries")
    if found.matched_db_index.size and found.matched_db_index.max() >= truth.n_db:
        raise InputError(matches, f"matches database frame {int(found.matched_db_index.max())}, the case has "
                                  f"{truth.n_db}")
    adapter = make_adapter(spec)
    distance = isinstance(adapter, DescriptorAdapter) and isinstance(adapter.search, NearestSearch)
    examples = choose_examples(truth, found, queries=queries)
    tables = tuple(read_frame_table(path) for path in frames)
    panels = example_panels(examples, db=db, query=query, frames=tables)
    with_truth = int((truth.has_true_match() & truth.known()).sum())
    n_correct = sum(e.correct for e in examples)
    note = (f"{n_correct} correct and {len(examples) - n_correct} wrong top-1 matches (full images) of "
            f"{with_truth} queries with a true match")
    if len(examples) < queries:
        note += f"; {queries} asked, the case has only {len(examples)}" if examples else \
            ": no query of this case has a true match, so there is nothing to show"
    _draw(examples, panels, title=title, note=note, score="distance" if distance else "score", out=out)


def _draw(examples: list[Example], panels: list[dict], *, title: str, note: str, score: str,
          out: str | Path) -> None:
    from placebench.atomic import atomic_path
    from placebench.reporting.figures import plt

    shape = next((p["query"][0].shape for p in panels), (1, 2))
    aspect = shape[0] / shape[1]
    rows = max(len(panels), 1)
    fig, axes = plt.subplots(rows, 3, figsize=(9, 0.9 + rows * (3 * aspect + 0.55)), squeeze=False)
    for row, (example, panel) in enumerate(zip(examples, panels)):
        verdict = "correct" if example.correct else "wrong"
        texts = {"query": f"query, frame {panel['query'][1]}",
                 "matched": (f"matched frame {panel['matched'][1]}: {verdict}, {score} {example.score:.4g}"
                             if panel["matched"][0] is not None else "no match (wrong)"),
                 "true": f"true match, frame {panel['true'][1]}"}
        for ax, name in zip(axes[row], ("query", "matched", "true")):
            image = panel[name][0]
            if image is not None:
                ax.imshow(image, cmap="gray" if image.ndim == 2 else None, vmin=0, vmax=255, interpolation="nearest")
            ax.set_title(texts[name], fontsize=8, color=("tab:green" if example.correct else "tab:red")
                         if name == "matched" else "black")
            ax.set_xticks([])
            ax.set_yticks([])
    if not panels:
        for ax in axes[0]:
            ax.axis("off")
    fig.suptitle(f"{title}\n{note}", fontsize=9)
    fig.tight_layout()
    with atomic_path(out) as tmp:
        fig.savefig(tmp, dpi=100, format="png", metadata={"Software": None})
    plt.close(fig)
