"""Loop closure within one traversal: the self-similarity matrix and loop-closure proposals.

A sequence is one traversal, or several driven one after the other (the route revisited in
another condition). Every frame proposes as its loop closure the most similar *earlier* frame of
the sequence, ignoring the last ``exclusion_frames`` frames (neighbours always look alike); the
proposal's score is that distance. A proposal is correct when the two frames show the same place:
positions within ``radius_m`` metres, or, for frame-synchronised traversals, frame indices within
the benchmark's tolerance (the same rule with the frame index as a one-dimensional position).
Sweeping a threshold on the score gives the loop-closure precision-recall curve, with the same
definitions as for place recognition (docs/metrics.md): recall counts the frames that do have an
earlier revisit.
"""

from __future__ import annotations

from pathlib import Path

from placebench.reporting.figures import plt
import numpy as np  # noqa: E402
from scipy.spatial import cKDTree  # noqa: E402

from placebench.adapters import Matches  # noqa: E402
from placebench.atomic import atomic_path  # noqa: E402
from placebench.truth.groundtruth import GroundTruth, from_pairs  # noqa: E402


def _earlier(n: int, *, exclusion_frames: int) -> np.ndarray:
    """bool (n, n): [i, j] is True where frame j may close a loop for frame i."""
    order = np.arange(n)
    return order[None, :] < order[:, None] - exclusion_frames


def loop_closure_proposals(distances: np.ndarray, *, exclusion_frames: int) -> Matches:
    """The most similar allowed earlier frame of every frame of a sequence.

    Parameters
    ----------
    distances : ndarray, shape (n, n), self-similarity distances in sequence order (lower is more similar).

    Returns
    -------
    Matches of n entries: ``matched_db_index`` the proposed earlier frame (-1 where none is allowed).
    """
    allowed = _earlier(len(distances), exclusion_frames=exclusion_frames)
    masked = np.where(allowed, np.asarray(distances, dtype=np.float64), np.inf)
    best = np.argmin(masked, axis=1)
    score = masked[np.arange(len(best)), best]
    has = np.isfinite(score)
    return Matches(np.where(has, best, -1).astype(np.int64), np.where(has, score, np.nan))


def loop_ground_truth(xy: np.ndarray, *, radius_m: float, exclusion_frames: int) -> GroundTruth:
    """True loop closures: allowed earlier frames within ``radius_m`` (frames without position have none).

    Parameters
    ----------
    xy : ndarray of float, shape (n, 2), positions in sequence order; NaN rows where a frame has none.
    """
    xy = np.asarray(xy, dtype=np.float64)
    valid = np.flatnonzero(np.isfinite(xy).all(axis=1))
    tree = cKDTree(xy[valid])
    pairs = tree.query_pairs(r=radius_m, output_type="ndarray")
    a, b = valid[pairs[:, 0]], valid[pairs[:, 1]]
    later, earlier = np.maximum(a, b), np.minimum(a, b)
    keep = earlier < later - exclusion_frames
    n = len(xy)
    return from_pairs(later[keep], earlier[keep], n_db=n, n_query=n, kind="loop_closure",
                      tolerance={"radius_m": float(radius_m), "exclusion_frames": int(exclusion_frames)})


def self_similarity_figure(distances: np.ndarray, *, path: str | Path, title: str) -> None:
    """The self-similarity matrix as a picture (darker = more similar)."""
    fig, ax = plt.subplots(figsize=(5, 4.4))
    image = ax.imshow(distances, cmap="viridis", interpolation="nearest")
    ax.set(xlabel="frame (position in the sequence)", ylabel="frame (position in the sequence)", title=title)
    fig.colorbar(image, ax=ax, label="distance (lower = more similar)")
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, metadata={"Software": None})
    plt.close(fig)
