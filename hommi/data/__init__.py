"""Datasets: the on-disk format, human-demonstration and robot-run ingest, conventions (see the module map in hommi/__init__.py)."""
