"""Matplotlib as every figure of placebench uses it: the file-only Agg backend, and no math text.

Labels and titles come from users (adapter labels, benchmark titles); with math text on, a label
such as ``cost $5 vs $10`` would be drawn as mathematics. Import ``plt`` from here.
"""

import matplotlib

matplotlib.use("Agg")
matplotlib.rcParams["text.parse_math"] = False

import matplotlib.pyplot as plt  # noqa: E402

__all__ = ["plt"]
