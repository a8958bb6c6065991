"""A learned stereo matcher plug-in: any disparity network exported to TorchScript (e.g. FoundationStereo).

Selected with ``matcher: torchscript`` and ``matcher_options: {path: model.pt, device: cuda}``. The export takes
``left, right`` float tensors (1, 3, H, W), RGB in [0, 255] (or ImageNet-normalised with ``normalize: true``),
H and W padded up to a multiple of ``pad_to``, and returns disparity (1, 1, H, W) or (1, H, W) in pixels of
the left image. Imported only when selected (torch is the ``policy`` extra, not a core dependency).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from common.errors import ConfigError
from common.stereo import RectifiedPair

_MEAN = (123.675, 116.28, 103.53)
_STD = (58.395, 57.12, 57.375)


class TorchScriptOptions(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    path: str = Field(description="TorchScript file of the disparity network")
    device: str = Field(default="cuda", description="torch device ('cuda', 'cuda:1', 'cpu')")
    pad_to: int = Field(default=32, ge=1, description="pad H and W up to a multiple of this (network stride)")
    normalize: bool = Field(default=False, description="ImageNet mean/std normalisation instead of raw 0..255")
    precision: Literal["fp32", "fp16"] = Field(default="fp32", description="fp16 runs under autocast on CUDA")


class TorchScriptMatcher:
    name = "torchscript"

    def __init__(self, pair: RectifiedPair, opts: TorchScriptOptions) -> None:
        import torch

        if not Path(opts.path).is_file():
            raise ConfigError(f"torchscript matcher: model file {opts.path!r} does not exist")
        if opts.device.startswith("cuda") and not torch.cuda.is_available():
            raise ConfigError(f"torchscript matcher: device {opts.device!r} requested but CUDA is not available")
        self.torch = torch
        self.pair = pair
        self.opts = opts
        self.device = torch.device(opts.device)
        self.model = torch.jit.load(opts.path, map_location=self.device).eval()

    def _tensor(self, img: np.ndarray) -> Any:
        t = self.torch.from_numpy(np.ascontiguousarray(img)).to(self.device).permute(2, 0, 1)[None].float()
        if self.opts.normalize:
            mean = self.torch.tensor(_MEAN, device=self.device).view(1, 3, 1, 1)
            std = self.torch.tensor(_STD, device=self.device).view(1, 3, 1, 1)
            t = (t - mean) / std
        h, w = img.shape[:2]
        p = self.opts.pad_to
        ph, pw = (-h) % p, (-w) % p
        if ph or pw:
            t = self.torch.nn.functional.pad(t, (0, pw, 0, ph), mode="replicate")
        return t

    def disparity(self, left: np.ndarray, right: np.ndarray) -> np.ndarray:
        torch = self.torch
        h, w = left.shape[:2]
        with torch.inference_mode():
            use_amp = self.opts.precision == "fp16" and self.device.type == "cuda"
            with torch.autocast("cuda", dtype=torch.float16, enabled=use_amp):
                d = self.model(self._tensor(left), self._tensor(right))
        d = d.reshape(d.shape[-2], d.shape[-1])[:h, :w]
        return d.float().cpu().numpy().astype(np.float32, copy=False)


def make_torchscript_matcher(pair: RectifiedPair, opts: dict[str, Any]) -> TorchScriptMatcher:
    return TorchScriptMatcher(pair, TorchScriptOptions.model_validate(opts))
