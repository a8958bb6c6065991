"""The ``hommi`` policy_server backend: serves a checkpoint (``BACKENDS['hommi']`` -> ``make_backend``).

Options (``HommiBackendOptions``; the ``backend.options`` dict of the server config)::

    {"checkpoint": "/path/to/ckpt_dir",   # required: a directory written by checkpoint.save_checkpoint
     "config": "no_active_neck",          # optional preset; its model part must match the checkpoint's
     "device": "auto", "precision": "auto", "compile": false, "cuda_graphs": false,
     "seed": 0, "weights": "auto", "num_inference_steps": null, "neck": null}

Per request: validate the window against ``obs_spec`` -> gripper-centric model inputs (``representation``) ->
DDIM sampling (``runner``) -> odometry-frame actions (T_p, 23) float64 for the wire ((T_p, 30) for ``head_pose``
models: the 23 columns, then the head pose, ``BackendMeta.head_pose``). Noise comes from a CPU
``torch.Generator`` seeded with ``seed`` (re-seeded by ``reset()``), so a seeded backend is deterministic
across devices and runs.
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Literal

import numpy as np
import torch
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from common.action_layout import LEFT_ROT6D, RIGHT_ROT6D
from common.errors import ConfigError, PolicyError
from common.schemas import ObservationWindow
from hommi.checkpoint import WeightsChoice, load_checkpoint
from hommi.config import PolicyConfig, get_config
from hommi.model.policy import HommiPolicy, batch_to_tensors
from hommi.representation.head_points import TokenSelectionCache
from hommi.representation.model_inputs import (
    OdomObservation,
    model_actions_to_wire,
    observation_to_model,
)
from hommi.representation.validation import obs_spec, validate_window
from hommi.runner import InferenceRunner, RunnerOptions, resolve_device
from hommi.synthetic import synthetic_window
from services.policy_server.backend import BackendMeta


class HommiBackendOptions(BaseModel):
    """Options of the ``hommi`` backend."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    checkpoint: str = Field(description="checkpoint directory (config.json, normalizer.json, *.safetensors)")
    config: str | None = Field(
        default=None,
        description="preset name (config.PRESETS) the checkpoint must match; its inference options (e.g. "
        "no_active_neck's neck='hold') apply. None: serve the checkpoint's own config.",
    )
    device: str = Field(default="auto", description="'auto' (cuda if available), 'cpu', 'cuda', 'cuda:1', ...")
    precision: Literal["auto", "bf16", "fp32"] = Field(
        default="auto", description="autocast dtype; 'auto' = bf16 on CUDA, fp32 on CPU"
    )
    compile: bool = Field(default=False, description="torch.compile the encoder and the DiT (slow first call)")
    cuda_graphs: bool = Field(default=False, description="capture the whole inference in a CUDA graph (CUDA only)")
    weights: WeightsChoice = Field(default="auto", description="'ema', 'model', or 'auto' (EMA when present)")
    seed: int | None = Field(default=None, description="noise seed; None draws one from the OS at start")
    num_inference_steps: int | None = Field(default=None, gt=0, description="override the DDIM step count")
    neck: Literal["policy", "hold"] | None = Field(default=None, description="override inference.neck")
    model_id: str | None = Field(default=None, description="override the reported model id")
    cpu_threads: int | None = Field(default=None, gt=0, description="torch.set_num_threads on CPU")
    obs_dt_tolerance: float = Field(default=0.5, ge=0, description="allowed relative deviation of step spacing")
    warmup_iters: int = Field(default=2, ge=1, description="inferences run by warmup()")


def _rotation_ok(a: np.ndarray) -> bool:
    """Every 6D block decodes to two orthonormal columns (the packed ones are already Gram-Schmidt'ed)."""
    for sl in (LEFT_ROT6D, RIGHT_ROT6D):
        c1, c2 = a[:, sl][:, :3], a[:, sl][:, 3:]
        if not (
            np.allclose(np.linalg.norm(c1, axis=1), 1.0, atol=1e-6)
            and np.allclose(np.linalg.norm(c2, axis=1), 1.0, atol=1e-6)
            and np.allclose(np.sum(c1 * c2, axis=1), 0.0, atol=1e-6)
        ):
            return False
    return True


class HommiBackend:
    """A ``PolicyBackend`` serving one ``HommiPolicy``."""

    def __init__(
        self,
        policy: HommiPolicy,
        cfg: PolicyConfig,
        opts: HommiBackendOptions,
        *,
        model_id: str | None = None,
    ) -> None:
        if policy.cfg != cfg.model:
            raise PolicyError("HommiBackend: the policy was built from a different model config")
        inference = cfg.inference if opts.neck is None else cfg.inference.model_copy(update={"neck": opts.neck})
        self.cfg = cfg.model_copy(update={"inference": inference})
        self.opts = opts
        self.device = resolve_device(opts.device)
        if self.device.type == "cpu" and opts.cpu_threads:
            torch.set_num_threads(opts.cpu_threads)
        precision = opts.precision
        if precision == "auto":
            precision = "bf16" if self.device.type == "cuda" else "fp32"
        self.runner = InferenceRunner(
            policy,
            RunnerOptions(
                device=self.device,
                autocast_dtype=torch.bfloat16 if precision == "bf16" else None,
                compile=opts.compile,
                cuda_graphs=opts.cuda_graphs,
                num_inference_steps=opts.num_inference_steps,
            ),
        )
        self.policy = self.runner.policy
        m = self.cfg.model
        self._meta = BackendMeta(
            model_id=model_id or opts.model_id or f"hommi:{self.cfg.name}",
            dt_ns=m.dt_ns,
            obs_steps=m.obs_steps,
            obs_dt_ns=m.obs_dt_ns,
            action_horizon=m.action_horizon,
            obs_spec=obs_spec(m),
            head_pose=m.action_space == "head_pose",
        )
        self._seed = opts.seed if opts.seed is not None else int.from_bytes(os.urandom(7), "little")
        self._generator = torch.Generator(device="cpu")
        self._cache = TokenSelectionCache()
        self._lock = threading.Lock()
        self.last_timings_ms: dict[str, float] = {}
        self.last_look_at_source = ""
        self.ready = False
        self.reset()

    # ------------------------------------------------------------------------------------------ protocol

    @property
    def meta(self) -> BackendMeta:
        return self._meta

    def warmup(self) -> None:
        """Runs ``warmup_iters`` inferences on a synthetic window (compiles / captures), then ``reset()``."""
        window = synthetic_window(self.cfg.model, seed=0)
        for _ in range(self.opts.warmup_iters):
            self.infer(window)
        self.reset()
        self.ready = True

    def reset(self) -> None:
        with self._lock:
            self._generator.manual_seed(self._seed)
            self._cache.clear()

    def infer(self, obs: ObservationWindow) -> np.ndarray:
        with self._lock:
            return self._infer(obs)

    def model_inputs(self, obs: ObservationWindow) -> tuple[OdomObservation, dict[str, np.ndarray]]:
        """Validated window -> (odometry-frame observation, model inputs of one sample, not batched). The
        training loader builds its samples with the same ``observation_to_model`` (train/serve test)."""
        validate_window(obs, self.cfg.model, obs_dt_tolerance=self.opts.obs_dt_tolerance)
        odom = OdomObservation.from_window(obs)
        try:
            return odom, observation_to_model(odom, self.cfg.model, cache=self._cache)
        except (ValueError, np.linalg.LinAlgError) as e:
            raise PolicyError(f"cannot build the model inputs: {e}") from e

    # ------------------------------------------------------------------------------------------ internals

    def _infer(self, obs: ObservationWindow) -> np.ndarray:
        t0 = time.perf_counter()
        m = self.cfg.model
        odom, inputs = self.model_inputs(obs)
        tensors = batch_to_tensors({k: v[None] for k, v in inputs.items()})
        noise = torch.randn(self.policy.noise_shape(1), generator=self._generator)
        t1 = time.perf_counter()
        try:
            actions_model = self.runner(tensors, noise)[0].numpy()
        except torch.cuda.OutOfMemoryError as e:
            raise PolicyError(f"out of GPU memory during inference: {e}") from e
        t2 = time.perf_counter()
        if not np.isfinite(actions_model).all():
            raise PolicyError("the model produced non-finite actions")
        try:
            out = model_actions_to_wire(actions_model, odom, m, self.cfg.inference)
        except ValueError as e:  # degenerate 6D rotation
            raise PolicyError(f"cannot decode the model's actions: {e}") from e
        actions = np.ascontiguousarray(out.actions, dtype=np.float64)
        if actions.shape != (m.action_horizon, 23) or not np.isfinite(actions).all() or not _rotation_ok(actions):
            raise PolicyError(f"decoded actions are invalid (shape {actions.shape})")
        if out.head_pose is not None:  # head_pose models (rgb_only): 23 wire columns, then the head pose
            head = np.asarray(out.head_pose, dtype=np.float64)
            if head.shape != (m.action_horizon, 7) or not np.isfinite(head).all():
                raise PolicyError(f"decoded head poses are invalid (shape {head.shape})")
            actions = np.concatenate([actions, head], axis=1)
        t3 = time.perf_counter()
        self.last_look_at_source = out.look_at_source
        self.last_timings_ms = {
            "prepare": (t1 - t0) * 1e3,
            "model": (t2 - t1) * 1e3,
            "decode": (t3 - t2) * 1e3,
            "total": (t3 - t0) * 1e3,
        }
        return actions


def make_backend(options: Mapping[str, Any]) -> HommiBackend:
    """The registry factory: validate ``options``, load the checkpoint, build the backend (not warmed up)."""
    try:
        opts = HommiBackendOptions.model_validate(dict(options))
    except ValidationError as e:
        raise ConfigError(f"invalid hommi backend options: {e}") from e
    expected = get_config(opts.config) if opts.config is not None else None
    loaded = load_checkpoint(Path(opts.checkpoint), expected=expected, weights=opts.weights, device="cpu")
    model_id = opts.model_id or f"hommi:{loaded.config.name}:{loaded.path.name}:{loaded.weights}"
    return HommiBackend(loaded.policy, loaded.config, opts, model_id=model_id)


__all__ = ["HommiBackend", "HommiBackendOptions", "make_backend"]
