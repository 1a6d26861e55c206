"""VLAD: vectors of locally aggregated descriptors (Jegou et al. 2010) of RootSIFT descriptors.

Each image gives SIFT descriptors (OpenCV's ``SIFT_create``) on a dense grid of keypoints (as the
dense VLAD of Torii et al. 2015), or at SIFT's detected keypoints, made RootSIFT (L1-normalised, then square-rooted; Arandjelovic and Zisserman 2012);
descriptors of no gradient at all are dropped. A codebook of K centres is learned on the
training images' descriptors by k-means (k-means++ seeding from ``numpy.random.default_rng(seed)``,
then Lloyd iterations until no assignment changes). An image's VLAD is, for every centre ``c_k``,
the sum of the residuals ``x - c_k`` of the descriptors nearest to it; each of the K residual
sums is L2-normalised (intra-normalisation), then every component raised to the power ``power``
keeping its sign (signed square root), then the whole (K * 128,) vector L2-normalised. With
``pca_dim``, the vector is projected on the ``pca_dim`` principal components of the training
images' VLADs and L2-normalised again. Images are compared by the squared Euclidean distance. An
image without descriptors (a textureless one) has the all-zero vector: at squared distance 1
from every described image and 0 from another empty one.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import cv2
import numpy as np

from placebench.adapters import DescriptorAdapter, Input
from placebench.adapters.distances import squared_euclidean

#: Length of a SIFT descriptor.
SIFT_LENGTH = 128
#: OpenCV sizes a SIFT keypoint so that a descriptor bin is 1.5 times its size wide: a dense
#: keypoint of this size has 4-pixel bins (a 16-pixel descriptor).
DENSE_SIZE = 8 / 3


@dataclass(frozen=True)
class VLADParams:
    clusters: int = 64
    """Codebook size K; the descriptor has K * 128 dimensions (or ``pca_dim``)."""
    root_sift: bool = True
    """RootSIFT (L1-normalise, then square root) instead of plain SIFT."""
    grid_step: int = 8
    """Above 0: a dense grid of keypoints this many pixels apart (4-pixel bins, one scale); 0: SIFT's
    detected keypoints (several times slower to describe)."""
    contrast_threshold: float = 0.04
    """SIFT detector's contrast threshold."""
    iterations: int = 30
    """Most Lloyd iterations of the codebook's k-means."""
    max_training_descriptors: int = 100_000
    """Training descriptors beyond this many are subsampled (seeded) before the codebook is learned."""
    power: float = 0.5
    """Exponent of the power-law normalisation (1: none)."""
    intra_normalise: bool = True
    """L2-normalise each centre's residual sum."""
    pca_dim: int = 0
    """Dimensions of the PCA projection fitted on the training VLADs; 0: none."""
    seed: int = 0
    """Seed of the k-means++ seeding and the subsampling."""


@functools.lru_cache(maxsize=8)
def dense_keypoints(height: int, width: int, step: int) -> tuple[cv2.KeyPoint, ...]:
    """A grid of keypoints ``step`` pixels apart, 8 pixels from the image's edges, row by row."""
    margin = 8
    return tuple(cv2.KeyPoint(float(x), float(y), DENSE_SIZE)
                 for y in range(margin, height - margin + 1, step)
                 for x in range(margin, width - margin + 1, step))


def sift_descriptors(image: np.ndarray, sift: cv2.SIFT, *, grid_step: int, root: bool) -> np.ndarray:
    """(Root)SIFT descriptors of one grey image, float32 (n, 128), in an order fixed by the
    keypoints (the grid's, or position, scale and angle of detected ones) so that sums over them
    do not depend on OpenCV's threads."""
    image = np.ascontiguousarray(image)
    if grid_step > 0:
        points = dense_keypoints(*image.shape, grid_step)
        _, descriptors = sift.compute(image, points) if points else ((), None)
    else:
        keypoints, descriptors = sift.detectAndCompute(image, None)
        if descriptors is not None and len(descriptors):
            keys = np.array([(k.pt[1], k.pt[0], k.size, k.angle, k.octave) for k in keypoints])
            descriptors = descriptors[np.lexsort(keys.T[::-1])]
    if descriptors is None or len(descriptors) == 0:
        return np.zeros((0, SIFT_LENGTH), np.float32)
    descriptors = np.asarray(descriptors, np.float32)
    descriptors = descriptors[descriptors.sum(axis=1) > 0]
    return root_sift(descriptors) if root else descriptors


def root_sift(descriptors: np.ndarray) -> np.ndarray:
    """RootSIFT of non-negative SIFT descriptors (n, 128) of positive sum: each L1-normalised,
    then square-rooted (so of unit L2 norm), float32 (n, 128)."""
    descriptors = np.asarray(descriptors, np.float32)
    return np.sqrt(descriptors / descriptors.sum(axis=1, keepdims=True))


def nearest_centre(points: np.ndarray, centres: np.ndarray) -> np.ndarray:
    """Index of the nearest centre (squared Euclidean, the first on ties) of each point, int64 (n,),
    of float32 points (n, D) and centres (K, D)."""
    distances = np.einsum("ij,ij->i", centres, centres)[None, :] - 2.0 * (points @ centres.T)
    return distances.argmin(axis=1)


def sums_by_label(values: np.ndarray, labels: np.ndarray, k: int) -> np.ndarray:
    """Sum of the rows of ``values`` (n, D) with each label 0..k-1, float64 (k, D), in row order."""
    sums = np.zeros((k, values.shape[1]), np.float64)
    np.add.at(sums, labels, np.asarray(values, np.float64))
    return sums


def _squared_distances(points: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """Squared Euclidean distance of each row of ``points`` (n, D) to ``centre`` (D,), float64 (n,)."""
    difference = points - centre
    return np.einsum("ij,ij->i", difference, difference)


def kmeans(points: np.ndarray, k: int, *, iterations: int, rng: np.random.Generator) -> np.ndarray:
    """k-means centres float32 (k, D) of float32 points (n, D), n >= k: k-means++ seeding (each next
    seed drawn with probability proportional to its squared distance to the nearest seed), then
    Lloyd iterations until no assignment changes or ``iterations`` have run; a centre left with no
    point keeps its place."""
    single = points.astype(np.float32)
    points = points.astype(np.float64)
    chosen = [int(rng.integers(len(points)))]
    nearest = _squared_distances(points, points[chosen[0]])
    for _ in range(1, k):
        if nearest.sum() <= 0:  # fewer distinct points than k: repeat the first
            chosen.append(chosen[0])
            continue
        chosen.append(int(rng.choice(len(points), p=nearest / nearest.sum())))
        nearest = np.minimum(nearest, _squared_distances(points, points[chosen[-1]]))
    centres = points[chosen].copy()
    labels = None
    for _ in range(iterations):
        new = nearest_centre(single, centres.astype(np.float32))
        if labels is not None and np.array_equal(new, labels):
            break
        labels = new
        counts = np.bincount(labels, minlength=k)
        sums = sums_by_label(points, labels, k)
        filled = counts > 0
        centres[filled] = sums[filled] / counts[filled, None]
    return centres.astype(np.float32)


def vlad_vector(descriptors: np.ndarray, centres: np.ndarray, *, intra_normalise: bool = True,
                power: float = 0.5) -> np.ndarray:
    """The normalised VLAD of one image's descriptors float32 (n, D) for centres float32 (K, D):
    residual sums per centre, intra-normalised, signed power, L2-normalised; float32 (K * D,), all
    zeros where n = 0."""
    k, dim = centres.shape
    if len(descriptors) == 0:
        return np.zeros(k * dim, np.float32)
    labels = nearest_centre(descriptors, centres)
    counts = np.bincount(labels, minlength=k)
    residuals = sums_by_label(descriptors, labels, k) - counts[:, None] * centres.astype(np.float64)
    if intra_normalise:
        norms = np.linalg.norm(residuals, axis=1, keepdims=True)
        residuals = np.divide(residuals, norms, out=np.zeros_like(residuals), where=norms > 0)
    vector = residuals.ravel()
    vector = np.sign(vector) * np.abs(vector) ** power
    norm = np.linalg.norm(vector)
    return (vector / norm if norm > 0 else vector).astype(np.float32)


def principal_components(vectors: np.ndarray, dim: int) -> tuple[np.ndarray, np.ndarray]:
    """(mean float64 (D,), the ``dim`` leading principal components float64 (dim, D) as rows, each
    signed so that its largest entry is positive) of vectors (N, D), N > dim."""
    vectors = vectors.astype(np.float64)
    mean = vectors.mean(axis=0)
    _, _, vt = np.linalg.svd(vectors - mean, full_matrices=False)
    components = vt[:dim]
    signs = np.sign(components[np.arange(dim), np.abs(components).argmax(axis=1)])
    return mean, components * signs[:, None]


class VLAD(DescriptorAdapter):
    name = "vlad"
    label = "VLAD (RootSIFT)"
    Params = VLADParams
    variants = {
        "vlad": {},
        "vlad-k16": {"clusters": 16},
        "vlad-k256": {"clusters": 256},
        "vlad-k64-pca128": {"pca_dim": 128},
        "vlad-detected": {"grid_step": 0},
    }
    fits = True
    #: each source at its own resolution and aspect, brought to a width of 320 to 640 pixels (so 640x360
    #: of Gardens Point's 960x540, the embedded 320x180 as it is, Nordland's 64x32 thumbnails upsampled)
    input = Input(source_widths=(320, 640))
    #: SIFT's smallest descriptors (16 pixels across) need room around them.
    min_size = (48, 48)

    def check_parameters(self) -> None:
        p = self.params
        for field in ("clusters", "iterations", "max_training_descriptors"):
            if getattr(p, field) < 1:
                raise ValueError(f"{field} must be at least 1, got {getattr(p, field)}")
        if p.grid_step < 0 or p.pca_dim < 0:
            raise ValueError(f"grid_step and pca_dim must be 0 or more, got {p.grid_step} and {p.pca_dim}")
        if not 0 < p.power <= 1:
            raise ValueError(f"power must be in (0, 1], got {p.power}")

    @property
    def dimensions(self) -> int:
        """Length of a descriptor row."""
        return self.params.pca_dim or self.params.clusters * SIFT_LENGTH

    def _descriptors(self, image: np.ndarray) -> np.ndarray:
        p = self.params
        sift = cv2.SIFT_create(contrastThreshold=p.contrast_threshold)
        return sift_descriptors(image, sift, grid_step=p.grid_step, root=p.root_sift)

    def fit(self, training_images: np.ndarray) -> None:
        """Learn the codebook (and the PCA) from training images uint8 (N, H, W)."""
        self.check_parameters()
        p = self.params
        if p.pca_dim and len(training_images) <= p.pca_dim:
            raise ValueError(f"a PCA to {p.pca_dim} dimensions needs more than {p.pca_dim} training images, "
                             f"got {len(training_images)}")
        per_image = [self._descriptors(image) for image in training_images]
        points = np.concatenate(per_image)
        if len(points) < p.clusters:
            raise ValueError(f"{len(points)} SIFT descriptors in {len(training_images)} training images: a codebook "
                             f"of {p.clusters} centres needs at least as many")
        rng = np.random.default_rng(p.seed)
        if len(points) > p.max_training_descriptors:
            points = points[np.sort(rng.choice(len(points), p.max_training_descriptors, replace=False))]
        model = {"centres": kmeans(points, p.clusters, iterations=p.iterations, rng=rng)}
        if p.pca_dim:
            vectors = np.stack([self._vlad(d, model["centres"]) for d in per_image])
            model["pca_mean"], model["pca_components"] = principal_components(vectors, p.pca_dim)
        self.load_model(model)

    def fitted_model(self) -> dict[str, np.ndarray]:
        self._require_fitted()
        return dict(self._model)

    def load_model(self, model: dict[str, np.ndarray]) -> None:
        p = self.params
        centres = np.asarray(model["centres"], np.float32)
        if centres.shape != (p.clusters, SIFT_LENGTH):
            raise ValueError(f"the codebook must have shape ({p.clusters}, {SIFT_LENGTH}), got {centres.shape}")
        loaded = {"centres": centres}
        if p.pca_dim:
            mean, components = np.asarray(model["pca_mean"]), np.asarray(model["pca_components"])
            if mean.shape != (centres.size,) or components.shape != (p.pca_dim, centres.size):
                raise ValueError(f"the PCA must have a mean of shape ({centres.size},) and components of shape "
                                 f"({p.pca_dim}, {centres.size}), got {mean.shape} and {components.shape}")
            loaded["pca_mean"], loaded["pca_components"] = mean, components
        self._model = loaded

    def _require_fitted(self) -> None:
        if getattr(self, "_model", None) is None:
            raise RuntimeError(f"{self.label} must be fitted (fit) or given its model (load_model) before it describes")

    def _vlad(self, descriptors: np.ndarray, centres: np.ndarray) -> np.ndarray:
        p = self.params
        return vlad_vector(descriptors, centres, intra_normalise=p.intra_normalise, power=p.power)

    def describe(self, images: np.ndarray) -> np.ndarray:
        """VLAD descriptors.

        Parameters
        ----------
        images : ndarray of uint8, shape (N, H, W)

        Returns
        -------
        ndarray of float32, shape (N, clusters * 128), or (N, pca_dim) with PCA: each row of unit
        L2 norm, or all zeros for an image without descriptors.
        """
        self._require_fitted()
        centres = self._model["centres"]
        rows = np.zeros((len(images), self.dimensions), np.float32)
        for i, image in enumerate(images):
            descriptors = self._descriptors(image)
            if len(descriptors) == 0:
                continue
            vector = self._vlad(descriptors, centres)
            if self.params.pca_dim:
                projected = self._model["pca_components"] @ (vector - self._model["pca_mean"])
                vector = projected / max(np.linalg.norm(projected), 1e-12)
            rows[i] = vector
        return rows

    def compare(self, db_features: np.ndarray, query_features: np.ndarray, *, n_db: int) -> np.ndarray:
        """Squared Euclidean distances between descriptors, float32 (b, q)."""
        return squared_euclidean(db_features, query_features)
