"""Evaluation of trained policies (``offline``: held-out action error of a checkpoint on a dataset)."""
