"""torch side of the data path: a ``Dataset`` over a sample table and the per-epoch ``DataLoader``.

Workers are spawned, not forked: a fork taken after the parent had used the blosc, OpenCV or torch thread
pools deadlocked a worker in CI (a 600 s hang on the first batch). Each worker re-opens the zarr store on first
use (``hommi.data.store.Dataset`` keys its handle by process id), so no zip handle is shared. Loading is deterministic
(augmentation runs in the model), and the loader gets its own ``torch.Generator``, so creating an iterator
never consumes the global RNG: a resumed run draws the same noise as an uninterrupted one.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
from torch.utils.data import DataLoader
from torch.utils.data import Dataset as TorchDataset

from hommi.data.sampler import FrozenSampleTable
from hommi.data.samples import TrainingSet
from hommi.representation.model_inputs import collate


class SampleDataset(TorchDataset[dict[str, np.ndarray]]):
    def __init__(self, data: TrainingSet, table: FrozenSampleTable) -> None:
        self.data = data
        self.table = table

    def __len__(self) -> int:
        return len(self.table)

    def __getitem__(self, i: int) -> dict[str, np.ndarray]:
        return self.data.sample(self.table, int(i))


def _worker_init(_: int) -> None:
    import cv2

    cv2.setNumThreads(1)
    torch.set_num_threads(1)


def make_loader(
    ds: SampleDataset, batches: Sequence[np.ndarray], *, num_workers: int, pin_memory: bool = False
) -> DataLoader[dict[str, np.ndarray]]:
    """A loader yielding collated numpy batches in exactly the order of ``batches``."""
    return DataLoader(
        ds,
        batch_sampler=[b.tolist() for b in batches],
        num_workers=num_workers,
        collate_fn=collate,
        pin_memory=False,
        worker_init_fn=_worker_init if num_workers else None,
        generator=torch.Generator().manual_seed(0),
        prefetch_factor=4 if num_workers else None,
        multiprocessing_context="spawn" if num_workers else None,
    )


__all__ = ["SampleDataset", "make_loader"]
