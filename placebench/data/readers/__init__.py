"""Readers of the field's dataset and ground-truth formats, one module each.

- :mod:`placebench.data.readers.vprbench`: VPR-Bench's ``ground_truth_new.npy`` (a pickled object array).
- :mod:`placebench.data.readers.tutorial`: the VPR tutorial's ``GT.npz`` (``GThard``, ``GTsoft``).
- :mod:`placebench.data.readers.utm`: UTM-named images (``@east@north@...@.jpg``) in ``database/`` and ``queries/``.

Each returns :class:`~placebench.truth.groundtruth.GroundTruth` with hard truth and, where the format
has one, a soft :class:`~placebench.truth.groundtruth.GroundTruth` beside it (see docs/metrics.md,
"Soft ground truth").
"""
