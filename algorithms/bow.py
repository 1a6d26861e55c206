"""BoW: a bag of binary words as in DBoW2 (Galvez-Lopez and Tardos 2012), the place recogniser of ORB-SLAM2.

Each image gives ORB keypoints and their 256-bit descriptors (OpenCV's ``ORB_create``, a fixed
number of features). A vocabulary tree of branching ``k`` and depth ``L`` (``k^L`` words) is
learned on the training images by hierarchical k-majority: at every node its descriptors are
split into ``k`` clusters by Hamming distance (k-means++ seeding, then assign and recompute until
no assignment changes), each centre the bitwise majority of its members (a bit is 1 where at
least half of them have it, DBoW2's rule). A descriptor's word is the leaf it reaches by going
down to the nearest child at every level. An image's vector weights each word by tf-idf
(``idf = log(N / N_w)``, N training images of which ``N_w`` hold word ``w``) and is L1-normalised.
Two vectors are compared by the L1 distance ``|v1 - v2|_1 = 2 - 2 sum(min(v1, v2))`` (DBoW2's score
is ``1 - |v1 - v2|_1 / 2``); an image without keypoints has the all-zero vector, at distance 2
(the largest) from every image, another empty one included.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from placebench.adapters import DescriptorAdapter, Input

#: Bytes of an ORB descriptor (256 bits).
WORD_BYTES = 32


@dataclass(frozen=True)
class BoWParams:
    features: int = 1000
    """ORB keypoints kept per image (ORB-SLAM2 keeps 1000)."""
    scale_factor: float = 1.2
    """Ratio between ORB's pyramid levels."""
    levels: int = 8
    """ORB's pyramid levels."""
    edge_threshold: int = 31
    """Border of ORB's pyramid levels where no keypoint is detected, pixels."""
    patch_size: int = 31
    """Side of the patch of ORB's binary tests, pixels."""
    fast_threshold: int = 20
    """Intensity threshold of the FAST corner detector."""
    branching: int = 10
    """Children of each node of the vocabulary tree (k)."""
    depth: int = 3
    """Levels of the vocabulary tree (L); the vocabulary has ``branching ** depth`` words."""
    iterations: int = 10
    """Most k-majority iterations at each node (fewer when the assignment stops changing)."""
    max_training_words: int = 200_000
    """Training descriptors beyond this many are subsampled (seeded) before the vocabulary is learned."""
    seed: int = 0
    """Seed of the k-means++ seeding and the subsampling."""


def orb_descriptors(image: np.ndarray, orb: cv2.ORB) -> np.ndarray:
    """ORB descriptors of one grey image, uint8 (n, 32), n = 0 where no keypoint is found."""
    _, descriptors = orb.detectAndCompute(np.ascontiguousarray(image), None)
    if descriptors is None:
        return np.zeros((0, WORD_BYTES), np.uint8)
    return descriptors


def hamming(words: np.ndarray, centres: np.ndarray) -> np.ndarray:
    """Hamming distances between binary words, int64 (n, m), of uint8 (n, B) and (m, B) words."""
    a = np.ascontiguousarray(words).view(np.uint64)
    b = np.ascontiguousarray(centres).view(np.uint64)
    distance = np.zeros((len(a), len(b)), np.int64)
    for lane in range(a.shape[1]):  # 64 bits at a time
        distance += np.bitwise_count(a[:, lane, None] ^ b[None, :, lane])
    return distance


def majority(words: np.ndarray) -> np.ndarray:
    """The bitwise majority of binary words uint8 (n, B), n >= 1: each bit 1 where at least half
    of the words have it (ties give 1), uint8 (B,)."""
    counts = np.unpackbits(words, axis=1).sum(axis=0, dtype=np.int64)
    return np.packbits(2 * counts >= len(words))


def k_majority(words: np.ndarray, k: int, *, iterations: int,
               rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Cluster binary words uint8 (n, B) into at most ``k`` clusters by Hamming distance.

    k-means++ seeding (each next seed drawn with probability proportional to its squared distance
    to the nearest seed), then assignment to the nearest centre (the first on ties) and bitwise
    majority centres, until no assignment changes or ``iterations`` have run. With ``n <= k``
    words, each distinct word is a centre.

    Returns
    -------
    centres : uint8 (c, B), c <= k
    labels : int64 (n,), the nearest centre of each word under the returned centres (every centre
        has at least one word).
    """
    if len(words) <= k:
        centres = np.unique(words, axis=0)
    else:
        chosen = [int(rng.integers(len(words)))]
        nearest = hamming(words, words[chosen]).ravel().astype(np.float64)
        while len(chosen) < k and nearest.sum() > 0:
            weights = nearest ** 2
            chosen.append(int(rng.choice(len(words), p=weights / weights.sum())))
            nearest = np.minimum(nearest, hamming(words, words[chosen[-1:]]).ravel())
        centres = words[chosen]
        labels = None
        for _ in range(iterations):
            new = hamming(words, centres).argmin(axis=1)
            if labels is not None and np.array_equal(new, labels):
                break
            labels = new
            centres = np.stack([majority(words[labels == c]) if np.any(labels == c) else centres[c]
                                for c in range(len(centres))])
    labels = hamming(words, centres).argmin(axis=1)
    used = np.unique(labels)
    centres = centres[used]
    return centres, np.searchsorted(used, labels)


class VocabularyTree:
    """A complete k-ary tree of binary centres, stored level by level.

    ``centres`` uint8 (nodes, B) and ``valid`` bool (nodes,) hold levels 1..L one after the other,
    level l at offset ``k + k^2 + ... + k^(l-1)``, the children of node j of a level at
    ``j * k .. j * k + k - 1`` of the next. Invalid nodes (a split into fewer than k clusters)
    are never chosen. Words are the leaves, 0 .. k^L - 1.
    """

    def __init__(self, centres: np.ndarray, valid: np.ndarray, *, branching: int, depth: int) -> None:
        nodes = sum(branching ** level for level in range(1, depth + 1))
        if centres.shape != (nodes, WORD_BYTES) or valid.shape != (nodes,):
            raise ValueError(f"a vocabulary tree of branching {branching} and depth {depth} has {nodes} nodes of "
                             f"{WORD_BYTES} bytes; got centres {centres.shape} and valid {valid.shape}")
        self.centres, self.valid = centres, valid.astype(bool)
        self.branching, self.depth = branching, depth
        self.offsets = [sum(branching ** level for level in range(1, l)) for l in range(1, depth + 1)]

    @property
    def words(self) -> int:
        return self.branching ** self.depth

    @classmethod
    def learn(cls, words: np.ndarray, *, branching: int, depth: int, iterations: int,
              rng: np.random.Generator) -> "VocabularyTree":
        """Hierarchical k-majority of binary words uint8 (n, B), n >= 1, level by level."""
        k = branching
        nodes = sum(k ** level for level in range(1, depth + 1))
        centres = np.zeros((nodes, WORD_BYTES), np.uint8)
        valid = np.zeros(nodes, bool)
        node_of = np.zeros(len(words), np.int64)  # each word's node at the level above (the root: 0)
        offset = 0
        for level in range(1, depth + 1):
            order = np.argsort(node_of, kind="stable")
            parents, starts = np.unique(node_of[order], return_index=True)
            child_of = np.empty_like(node_of)
            for parent, members in zip(parents, np.split(order, starts[1:])):
                found, labels = k_majority(words[members], k, iterations=iterations, rng=rng)
                children = parent * k + np.arange(len(found))
                centres[offset + children] = found
                valid[offset + children] = True
                child_of[members] = children[labels]
            node_of = child_of
            offset += k ** level
        return cls(centres, valid, branching=branching, depth=depth)

    def leaves(self, words: np.ndarray) -> np.ndarray:
        """The word (leaf) of each binary word uint8 (n, B), int64 (n,)."""
        k = self.branching
        node = np.zeros(len(words), np.int64)
        for offset in self.offsets:
            children = node[:, None] * k + np.arange(k)
            a = np.ascontiguousarray(words).view(np.uint64)
            b = self.centres.view(np.uint64)[offset + children]  # (n, k, lanes)
            distance = np.zeros(children.shape, np.int64)
            for lane in range(a.shape[1]):
                distance += np.bitwise_count(a[:, lane, None] ^ b[:, :, lane])
            distance[~self.valid[offset + children]] = np.iinfo(np.int64).max
            node = children[np.arange(len(words)), distance.argmin(axis=1)]
        return node


def inverse_document_frequency(leaves_per_image: list[np.ndarray], words: int) -> np.ndarray:
    """``log(N / N_w)`` for each word, float64 (words,), of the words of N training images;
    0 for a word no training image holds."""
    holding = np.zeros(words, np.int64)
    for leaves in leaves_per_image:
        holding[np.unique(leaves)] += 1
    idf = np.zeros(words)
    seen = holding > 0
    idf[seen] = np.log(len(leaves_per_image) / holding[seen])
    return idf


def bow_vector(leaves: np.ndarray, idf: np.ndarray) -> np.ndarray:
    """The L1-normalised tf-idf vector of an image's words int64 (n,), float32 (V,); all zeros
    where the image has no word of non-zero weight."""
    weighted = np.bincount(leaves, minlength=len(idf)) * idf
    total = weighted.sum()
    return (weighted / total if total > 0 else weighted).astype(np.float32)


def l1_distances(db: np.ndarray, query: np.ndarray, *, chunk_elements: int = 1 << 22) -> np.ndarray:
    """``2 - 2 sum(min(a, b))`` for every pair of non-negative vectors float32 (b, V) and (q, V):
    their L1 distance where both are L1-normalised; 2 where either is all zeros. float32 (b, q),
    computed over the words either block uses, a few query rows at a time."""
    used = db.any(axis=0) & query.any(axis=0)
    a, b = np.ascontiguousarray(db[:, used]), np.ascontiguousarray(query[:, used])
    shared = np.zeros((len(a), len(b)), np.float32)
    step = max(1, chunk_elements // max(1, a.size))
    for start in range(0, len(b), step):
        shared[:, start:start + step] = np.minimum(a[:, None, :], b[None, start:start + step, :]).sum(axis=2)
    return np.clip(2.0 - 2.0 * shared, 0.0, 2.0).astype(np.float32)


class BoW(DescriptorAdapter):
    name = "bow"
    label = "BoW (ORB, DBoW2)"
    Params = BoWParams
    variants = {
        "bow": {},
        "bow-k100": {"depth": 2},
        "bow-k10000": {"depth": 4},
    }
    fits = True
    #: each source at its own resolution and aspect, brought to a width of 320 to 640 pixels (so 640x360
    #: of Gardens Point's 960x540, the embedded 320x180 as it is, Nordland's 64x32 thumbnails upsampled)
    input = Input(source_widths=(320, 640))
    #: ORB finds keypoints only beyond its 31-pixel edge threshold; smaller images have none.
    min_size = (96, 96)

    def check_parameters(self) -> None:
        p = self.params
        for field in ("features", "levels", "edge_threshold", "patch_size", "iterations", "max_training_words"):
            if getattr(p, field) < 1:
                raise ValueError(f"{field} must be at least 1, got {getattr(p, field)}")
        if p.branching < 2 or p.depth < 1:
            raise ValueError(f"a vocabulary tree needs branching >= 2 and depth >= 1, got {p.branching} and {p.depth}")
        if p.scale_factor <= 1:
            raise ValueError(f"scale_factor must be above 1, got {p.scale_factor}")

    def _orb(self) -> cv2.ORB:
        p = self.params
        return cv2.ORB_create(nfeatures=p.features, scaleFactor=p.scale_factor, nlevels=p.levels,
                              edgeThreshold=p.edge_threshold, patchSize=p.patch_size, fastThreshold=p.fast_threshold)

    def fit(self, training_images: np.ndarray) -> None:
        """Learn the vocabulary tree and the idf weights from training images uint8 (N, H, W)."""
        self.check_parameters()
        p = self.params
        orb = self._orb()
        per_image = [orb_descriptors(image, orb) for image in training_images]
        words = np.concatenate(per_image)
        if len(words) == 0:
            raise ValueError(f"no ORB keypoints in any of the {len(training_images)} training images: "
                             "no vocabulary can be learned")
        rng = np.random.default_rng(p.seed)
        if len(words) > p.max_training_words:
            words = words[np.sort(rng.choice(len(words), p.max_training_words, replace=False))]
        tree = VocabularyTree.learn(words, branching=p.branching, depth=p.depth, iterations=p.iterations, rng=rng)
        idf = inverse_document_frequency([tree.leaves(d) for d in per_image], tree.words)
        self.load_model({"centres": tree.centres, "valid": tree.valid.astype(np.uint8), "idf": idf})

    def fitted_model(self) -> dict[str, np.ndarray]:
        tree = self._fitted()
        return {"centres": tree.centres, "valid": tree.valid.astype(np.uint8), "idf": self._idf}

    def load_model(self, model: dict[str, np.ndarray]) -> None:
        p = self.params
        tree = VocabularyTree(np.asarray(model["centres"], np.uint8), np.asarray(model["valid"]),
                              branching=p.branching, depth=p.depth)
        idf = np.asarray(model["idf"], np.float64)
        if idf.shape != (tree.words,):
            raise ValueError(f"the idf weights must have shape ({tree.words},), got {idf.shape}")
        self._tree, self._idf = tree, idf

    def _fitted(self) -> VocabularyTree:
        tree = getattr(self, "_tree", None)
        if tree is None:
            raise RuntimeError(f"{self.label} must be fitted (fit) or given its model (load_model) before it describes")
        return tree

    def describe(self, images: np.ndarray) -> np.ndarray:
        """tf-idf vectors of the images' ORB words.

        Parameters
        ----------
        images : ndarray of uint8, shape (N, H, W)

        Returns
        -------
        ndarray of float32, shape (N, branching ** depth): each row L1-normalised, or all zeros for
        an image without keypoints.
        """
        tree = self._fitted()
        orb = self._orb()
        rows = np.zeros((len(images), tree.words), np.float32)
        for i, image in enumerate(images):
            descriptors = orb_descriptors(image, orb)
            if len(descriptors):
                rows[i] = bow_vector(tree.leaves(descriptors), self._idf)
        return rows

    def compare(self, db_features: np.ndarray, query_features: np.ndarray, *, n_db: int) -> np.ndarray:
        """L1 distances between the tf-idf vectors, float32 (b, q), from 0 (same words) to 2."""
        return l1_distances(np.asarray(db_features, np.float32), np.asarray(query_features, np.float32))
