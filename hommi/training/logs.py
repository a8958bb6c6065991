"""Training logs a person can read: TensorBoard event files, ``metrics.jsonl`` and ``curves.png``."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any


class RunLog:
    """Scalars to TensorBoard (``<run>/tb``) and one JSON object per line (``<run>/metrics.jsonl``); ``plot()``
    draws the train loss and every validation metric (matplotlib, Agg) to ``<run>/curves.png``."""

    def __init__(self, run_dir: Path, *, enabled: bool = True) -> None:
        self.dir = Path(run_dir)
        self.enabled = enabled
        self._tb: Any = None
        if enabled:
            from torch.utils.tensorboard import SummaryWriter

            self.dir.mkdir(parents=True, exist_ok=True)
            self._tb = SummaryWriter(str(self.dir / "tb"))
        self.path = self.dir / "metrics.jsonl"

    def scalars(self, step: int, values: dict[str, float], **extra: Any) -> None:
        if not self.enabled:
            return
        for k, v in values.items():
            self._tb.add_scalar(k, v, step)
        with self.path.open("a") as f:
            f.write(json.dumps({"step": step, **extra, **values}, sort_keys=True) + "\n")

    def records(self) -> list[dict[str, Any]]:
        if not self.path.exists():
            return []
        return [json.loads(line) for line in self.path.read_text().splitlines() if line.strip()]

    def plot(self) -> Path | None:
        if not self.enabled:
            return None
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        recs = self.records()
        train = [(r["step"], r["train/loss"]) for r in recs if "train/loss" in r]
        val_keys = sorted({k for r in recs for k in r if k.startswith("val/")})
        n = 1 + len(val_keys)
        cols = min(3, n)
        rows = (n + cols - 1) // cols
        fig, axes = plt.subplots(rows, cols, figsize=(5 * cols, 3.2 * rows), squeeze=False)
        ax = axes[0][0]
        if train:
            ax.plot(*zip(*train, strict=True), lw=0.8)
        ax.set(title="train/loss", xlabel="optimizer step", yscale="log")
        for i, key in enumerate(val_keys, start=1):
            ax = axes[i // cols][i % cols]
            pts = [(r["step"], r[key]) for r in recs if key in r]
            ax.plot(*zip(*pts, strict=True), marker="o", ms=3)
            ax.set(title=key, xlabel="optimizer step")
        for j in range(n, rows * cols):
            axes[j // cols][j % cols].axis("off")
        fig.tight_layout()
        out = self.dir / "curves.png"
        fig.savefig(out, dpi=90)
        plt.close(fig)
        return out

    def close(self) -> None:
        if self._tb is not None:
            self._tb.close()


__all__ = ["RunLog"]
