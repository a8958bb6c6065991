"""Datasets: episodes, the on-disk format, human-demo and robot-run ingest, conventions (map: hommi/__init__.py)."""
