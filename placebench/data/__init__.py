"""Data and frames: image folders and videos as frame tables, GPS logs and tracks, the field's dataset readers."""
