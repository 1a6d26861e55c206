"""Loop closure within one traversal: the self-similarity matrix and loop-closure proposals.

Every frame proposes as its loop closure the most similar *earlier* frame, ignoring the frames of
the last ``exclusion_frames`` frame indices (neighbours always look alike); the proposal's score
is that distance. A proposal is correct when the two frames' positions lie within ``radius_m``.
Sweeping a threshold on the score gives the loop-closure precision-recall curve, with the same
definitions as for place recognition (docs/metrics.md): recall counts the frames that do have an
earlier revisit.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from scipy.spatial import cKDTree  # noqa: E402

from placebench.adapters import Matches  # noqa: E402
from placebench.atomic import atomic_path  # noqa: E402
from placebench.groundtruth import GroundTruth, from_pairs  # noqa: E402


def _earlier(frame_index: np.ndarray, *, exclusion_frames: int) -> np.ndarray:
    """bool (n, n): [i, j] is True where frame j may close a loop for frame i."""
    frame_index = np.asarray(frame_index, dtype=np.int64)
    return frame_index[None, :] < frame_index[:, None] - exclusion_frames


def loop_closure_proposals(distances: np.ndarray, frame_index: np.ndarray, *, exclusion_frames: int) -> Matches:
    """The most similar allowed earlier frame of every frame.

    Parameters
    ----------
    distances : ndarray, shape (n, n), self-similarity distances (symmetric, lower is more similar).
    frame_index : ndarray of int, shape (n,), increasing frame numbers.

    Returns
    -------
    Matches of n entries: ``matched_db_index`` the proposed earlier frame (-1 where none is allowed).
    """
    allowed = _earlier(frame_index, exclusion_frames=exclusion_frames)
    masked = np.where(allowed, np.asarray(distances, dtype=np.float64), np.inf)
    best = np.argmin(masked, axis=1)
    score = masked[np.arange(len(best)), best]
    has = np.isfinite(score)
    return Matches(np.where(has, best, -1).astype(np.int64), np.where(has, score, np.nan))


def loop_ground_truth(xy: np.ndarray, frame_index: np.ndarray, *, radius_m: float,
                      exclusion_frames: int) -> GroundTruth:
    """True loop closures: allowed earlier frames within ``radius_m`` (frames without position have none).

    Parameters
    ----------
    xy : ndarray of float, shape (n, 2), metres; NaN rows where a frame has no position.
    frame_index : ndarray of int, shape (n,).
    """
    xy = np.asarray(xy, dtype=np.float64)
    valid = np.flatnonzero(np.isfinite(xy).all(axis=1))
    tree = cKDTree(xy[valid])
    pairs = tree.query_pairs(r=radius_m, output_type="ndarray")
    a, b = valid[pairs[:, 0]], valid[pairs[:, 1]]
    frame_index = np.asarray(frame_index, dtype=np.int64)
    later, earlier = np.where(frame_index[a] > frame_index[b], a, b), np.where(frame_index[a] > frame_index[b], b, a)
    keep = frame_index[earlier] < frame_index[later] - exclusion_frames
    n = len(frame_index)
    return from_pairs(later[keep], earlier[keep], n_db=n, n_query=n, kind="loop_closure",
                      tolerance={"radius_m": float(radius_m), "exclusion_frames": int(exclusion_frames)})


def self_similarity_figure(distances: np.ndarray, *, path: str | Path, title: str) -> None:
    """The self-similarity matrix as a picture (darker = more similar)."""
    fig, ax = plt.subplots(figsize=(5, 4.4))
    image = ax.imshow(distances, cmap="viridis", interpolation="nearest")
    ax.set(xlabel="frame (position in the traversal)", ylabel="frame (position in the traversal)", title=title)
    fig.colorbar(image, ax=ax, label="distance (lower = more similar)")
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, metadata={"Software": None})
    plt.close(fig)
