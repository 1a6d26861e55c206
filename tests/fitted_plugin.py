"""A third-party adapter that fits and declares its own input: PCA of the pixels of 96x48 colour
frames (each resized to 12x6, patch-normalised over its three channels, flattened), the
components signed so that their largest entry is positive, compared by Euclidean distance."""

from __future__ import annotations

import sys
import textwrap
from contextlib import contextmanager
from pathlib import Path

import numpy as np
from plugin_helpers import install_plugin

INPUT_NAME = "96x48-rgb"

SOURCE = textwrap.dedent('''
    from dataclasses import dataclass
    from typing import ClassVar

    import cv2
    import numpy as np
    from scipy.spatial.distance import cdist

    from placebench.adapters import DescriptorAdapter, Input


    @dataclass(frozen=True)
    class Params:
        components: int = 5


    def normalised_pixels(images):
        rows = []
        for image in images:
            small = cv2.resize(np.ascontiguousarray(image), (12, 6), interpolation=cv2.INTER_AREA).astype(np.float64)
            rows.append(((small - small.mean()) / max(small.std(), 1e-9)).ravel())
        return np.stack(rows)


    class ColourPCA(DescriptorAdapter):
        name, label, Params, variants = "colourpca", "Colour PCA", Params, {"colourpca": {}}
        fits = True
        input: ClassVar[Input] = Input(width=96, height=48, colour=True)

        def fit(self, training_images):
            pixels = normalised_pixels(training_images)
            mean = pixels.mean(axis=0)
            _, _, vt = np.linalg.svd(pixels - mean, full_matrices=False)
            components = vt[: self.params.components]
            signs = np.sign(components[np.arange(len(components)), np.abs(components).argmax(axis=1)])
            self.load_model({"mean": mean, "components": components * signs[:, None]})

        def fitted_model(self):
            return {"mean": self.mean, "components": self.components}

        def load_model(self, model):
            self.mean, self.components = model["mean"], model["components"]

        def describe(self, images):
            if not hasattr(self, "components"):
                raise RuntimeError("ColourPCA describes only once fitted")
            return ((normalised_pixels(images) - self.mean) @ self.components.T).astype(np.float32)

        def compare(self, db_features, query_features, *, n_db):
            return cdist(db_features, query_features).astype(np.float32)
''')


def install_colour_pca(site: Path) -> dict[str, str]:
    """Install the adapter as the plug-in ``colourpca`` in ``site``; the environment that finds it."""
    return install_plugin(site, "colourpcavpr", SOURCE, package=True,
                          entry_points={"placebench.adapters": {"colourpca": "colourpcavpr:ColourPCA"}})


@contextmanager
def registered_colour_pca(site: Path):
    """The adapter installed in ``site`` and registered in this process while the block runs; yields
    its module."""
    install_colour_pca(site)
    sys.path.insert(0, str(site))
    try:
        import colourpcavpr
        from placebench.adapters.registry import registry

        registry().variants["colourpca"] = (colourpcavpr.ColourPCA, {})
        try:
            yield colourpcavpr
        finally:
            del registry().variants["colourpca"]
    finally:
        sys.path.remove(str(site))
        sys.modules.pop("colourpcavpr", None)


def by_hand_features(training: np.ndarray, images: np.ndarray, *, components: int = 5) -> np.ndarray:
    """The adapter's features of ``images`` once fitted on ``training``, from the covariance's
    eigenvectors (not the SVD the adapter uses); float64 (N, components)."""
    import cv2

    def pixels(frames):
        small = [cv2.resize(np.ascontiguousarray(f), (12, 6), interpolation=cv2.INTER_AREA).astype(np.float64)
                 for f in frames]
        return np.stack([((s - s.mean()) / max(s.std(), 1e-9)).ravel() for s in small])

    train = pixels(training)
    mean = train.mean(axis=0)
    values, vectors = np.linalg.eigh(np.cov(train - mean, rowvar=False))
    top = vectors[:, np.argsort(values)[::-1][:components]].T
    top = top * np.sign(top[np.arange(components), np.abs(top).argmax(axis=1)])[:, None]
    return (pixels(images) - mean) @ top.T
