"""torchrun driver for ``test_training.py::test_ddp_resume_continues_every_ranks_rng`` (not a test module).

    torchrun --standalone --nproc_per_node=2 -m tests.hommi.ddp_resume DATA OUT

Three trainings in one process group (gloo on CPU): ``OUT/straight`` runs 5 optimizer steps; ``OUT/resumed``
runs 2 (stopped mid-epoch) and is then resumed to 5. Each rank draws its own noise (seed + rank), so the
resumed run matches the straight one only when every rank continues its own RNG stream.
"""

from __future__ import annotations

import sys
from pathlib import Path

from hommi.config import _update, get_config
from hommi.training.loop import Trainer

NET = {"wrist": {"image_size": 32}, "head": {"image_size": 32, "num_tokens": 4}, "dit": {"dim": 64, "num_heads": 2}}


def run(data: str, out: Path, max_steps: int, *, resume: bool = False) -> Trainer:
    train = {
        "batch_size": 1,
        "num_workers": 0,
        "max_steps": max_steps,
        "epochs": 4,
        "val_every_epochs": 1,
        "checkpoint_every_epochs": 1,
        "log_every_steps": 1,
        # 9 training samples per rank pair -> 4 batches of 2 per epoch: step 2 stops mid-epoch, 5 crosses one
        "sampler": {"val_ratio": 0.5, "query_period_s": 0.1},
    }
    t = Trainer(_update(get_config("tiny"), model=NET, train=train), [data], out, progress_bar=False, resume=resume)
    t.fit()
    return t


def main(argv: list[str]) -> int:
    data, out = argv[0], Path(argv[1])
    run(data, out / "straight", 5)
    run(data, out / "resumed", 2)
    last = run(data, out / "resumed", 5, resume=True)
    last.close()  # the process group is shared by the three trainings and torn down once
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
