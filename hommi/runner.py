"""Executes one policy inference on a device: bf16 autocast, optional torch.compile and CUDA-graph replay.

- Autocast (``bf16`` on CUDA by default) covers the encoder and the DiT; the normalizer and the DDIM updates
  run in float32 (``ddim``, ``normalizer``).
- ``compile``: ``torch.compile`` of ``policy.encode`` and of the DiT (static shapes: batch 1, the obs_spec
  sizes). The policy module itself is not wrapped, so its state dict keeps its names.
- ``cuda_graphs``: the whole inference (three image encodings, 3D tokens, 16 DDIM steps, unnormalisation) is
  captured once per input shape into a ``torch.cuda.CUDAGraph`` and replayed; inputs are copied into static
  buffers. The DDIM coefficients are Python constants, so nothing in the captured region syncs with the host.
  A failed capture raises ``PolicyError`` naming the cause (switch ``cuda_graphs`` off to run eagerly).
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass

import torch

from common.errors import PolicyError
from hommi.model.policy import HommiPolicy


@dataclass(frozen=True)
class RunnerOptions:
    device: torch.device
    autocast_dtype: torch.dtype | None = None  # None: float32
    compile: bool = False
    cuda_graphs: bool = False
    num_inference_steps: int | None = None


def resolve_device(name: str) -> torch.device:
    """``auto`` -> ``cuda`` when available, else ``cpu``; otherwise the named device (checked)."""
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    try:
        dev = torch.device(name)
    except RuntimeError as e:
        raise PolicyError(f"invalid device {name!r}: {e}") from e
    if dev.type == "cuda" and not torch.cuda.is_available():
        raise PolicyError(f"device {name!r} requested but CUDA is not available")
    return dev


class InferenceRunner:
    """``runner(obs, noise) -> actions`` (B, T_p, D_a) float32 on the CPU, model frame, not normalised."""

    def __init__(self, policy: HommiPolicy, opts: RunnerOptions) -> None:
        if opts.cuda_graphs and opts.device.type != "cuda":
            raise PolicyError(f"cuda_graphs needs a CUDA device, got {opts.device}")
        self.policy = policy.to(opts.device).eval()
        self.opts = opts
        self._encode: Callable[..., torch.Tensor] = policy.encode
        self._denoiser: Callable[..., torch.Tensor] = policy.denoiser
        if opts.compile:
            self._encode = torch.compile(policy.encode, dynamic=False)
            self._denoiser = torch.compile(policy.denoiser, dynamic=False)
        self._graph: torch.cuda.CUDAGraph | None = None
        self._graph_key: tuple[tuple[str, tuple[int, ...], torch.dtype], ...] | None = None
        self._static_in: dict[str, torch.Tensor] = {}
        self._static_noise: torch.Tensor | None = None
        self._static_out: torch.Tensor | None = None

    @contextlib.contextmanager
    def _autocast(self) -> Iterator[None]:
        dt = self.opts.autocast_dtype
        if dt is None:
            yield
            return
        # cache_enabled=False: autocast's weight-cast cache must not outlive a CUDA-graph capture
        with torch.autocast(device_type=self.opts.device.type, dtype=dt, cache_enabled=not self.opts.cuda_graphs):
            yield

    def _sample(self, obs: Mapping[str, torch.Tensor], noise: torch.Tensor) -> torch.Tensor:
        with self._autocast():
            cond = self._encode(obs)
            x = self.policy.schedule.sample(
                lambda x, t: self._denoiser(x, t, cond), noise, self.opts.num_inference_steps
            )
        return self.policy.normalizer.unnormalize(x, "action")

    def _to_device(self, obs: Mapping[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        return {k: v.to(self.opts.device, non_blocking=True) for k, v in obs.items()}

    @torch.inference_mode()
    def __call__(self, obs: Mapping[str, torch.Tensor], noise: torch.Tensor) -> torch.Tensor:
        if not self.opts.cuda_graphs:
            out = self._sample(self._to_device(obs), noise.to(self.opts.device))
            return out.float().cpu()
        key = (
            *sorted((k, tuple(v.shape), v.dtype) for k, v in obs.items()),
            ("__noise__", tuple(noise.shape), noise.dtype),
        )
        if self._graph is None or key != self._graph_key:
            self._capture(obs, noise, key)
        assert self._static_noise is not None and self._static_out is not None and self._graph is not None
        for k, v in obs.items():
            self._static_in[k].copy_(v, non_blocking=True)
        self._static_noise.copy_(noise, non_blocking=True)
        self._graph.replay()
        return self._static_out.float().cpu()

    def _capture(self, obs: Mapping[str, torch.Tensor], noise: torch.Tensor, key: tuple) -> None:  # type: ignore[type-arg]
        self._static_in = {k: v.to(self.opts.device).clone() for k, v in obs.items()}
        self._static_noise = noise.to(self.opts.device).clone()
        try:
            side = torch.cuda.Stream()
            side.wait_stream(torch.cuda.current_stream())
            with torch.cuda.stream(side):
                for _ in range(3):  # warm-up: allocator, cuBLAS handles, compiled kernels
                    self._sample(self._static_in, self._static_noise)
            torch.cuda.current_stream().wait_stream(side)
            graph = torch.cuda.CUDAGraph()
            with torch.cuda.graph(graph):
                self._static_out = self._sample(self._static_in, self._static_noise)
        except RuntimeError as e:
            self._graph = None
            raise PolicyError(f"CUDA-graph capture of the HoMMI inference failed (set cuda_graphs=false): {e}") from e
        torch.cuda.synchronize()
        self._graph = graph
        self._graph_key = key


__all__ = ["InferenceRunner", "RunnerOptions", "resolve_device"]
