"""The embedded default dataset: its generator."""
