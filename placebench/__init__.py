"""placebench: reproducible benchmarks for visual place recognition under appearance change."""

__version__ = "0.1.0"
