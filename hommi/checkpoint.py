"""Policy checkpoints: a directory of safetensors weights and JSON metadata; no pickle anywhere.

Layout::

    config.json         {"format": "hommi-policy", "format_version": 1, "config": PolicyConfig, "info": {...}}
    normalizer.json     NormalizerStats (min / max / kind per column)
    model.safetensors   the trained weights (state dict of ``HommiPolicy``)
    ema.safetensors     the EMA weights (optional; preferred for serving)

Each safetensors file carries ``format`` and ``architecture_sha256`` (of ``ModelConfig.architecture_dict``) in
its metadata, so a weights file cannot silently be paired with another config. Loading refuses a checkpoint
whose architecture differs from the expected config (``CheckpointMismatch`` lists every differing field), and
loads weights strictly (missing, unexpected or mis-shaped tensors are named).
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import torch
from safetensors import safe_open
from safetensors.torch import load_file, save_file
from torch import nn

from common.errors import ConfigError, PolicyError
from hommi.config import PolicyConfig, config_from_json
from hommi.model.normalizer import NormalizerStats
from hommi.model.policy import HommiPolicy

FORMAT = "hommi-policy"
FORMAT_VERSION = 1
CONFIG_FILE = "config.json"
NORMALIZER_FILE = "normalizer.json"
MODEL_FILE = "model.safetensors"
EMA_FILE = "ema.safetensors"

WeightsChoice = Literal["auto", "ema", "model"]


class CheckpointError(PolicyError):
    """A checkpoint is missing, malformed, or its weights do not fit its config."""


class CheckpointMismatch(CheckpointError):
    """The checkpoint's model config differs from the one the backend was configured with."""


def architecture_sha256(cfg: PolicyConfig) -> str:
    blob = json.dumps(cfg.model.architecture_dict(), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(blob.encode()).hexdigest()


def config_diff(a: Any, b: Any, path: str = "") -> list[str]:
    """Dotted paths where two JSON-like values differ, with both values."""
    if isinstance(a, dict) and isinstance(b, dict):
        out: list[str] = []
        for k in sorted(set(a) | set(b)):
            sub = f"{path}.{k}" if path else str(k)
            if k not in a or k not in b:
                out.append(f"{sub}: {a.get(k, '<absent>')!r} vs {b.get(k, '<absent>')!r}")
            else:
                out.extend(config_diff(a[k], b[k], sub))
        return out
    return [] if a == b else [f"{path}: {a!r} vs {b!r}"]


def _write_json(path: Path, data: dict[str, Any]) -> None:
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(data, indent=2, sort_keys=True) + "\n")
    os.replace(tmp, path)


def _state_dict(module: nn.Module) -> dict[str, torch.Tensor]:
    return {k: v.detach().to("cpu").contiguous().clone() for k, v in module.state_dict().items()}


def save_checkpoint(
    path: str | Path,
    cfg: PolicyConfig,
    policy: HommiPolicy,
    *,
    ema: nn.Module | None = None,
    info: dict[str, Any] | None = None,
) -> Path:
    """Write a checkpoint directory (created if needed; existing files are replaced)."""
    if policy.cfg != cfg.model:
        raise CheckpointError("save_checkpoint: the policy was built from a different model config than cfg.model")
    out = Path(path)
    out.mkdir(parents=True, exist_ok=True)
    meta = {
        "format": FORMAT,
        "format_version": str(FORMAT_VERSION),
        "architecture_sha256": architecture_sha256(cfg),
    }
    for fname, module in ((MODEL_FILE, policy), (EMA_FILE, ema)):
        if module is None:
            continue
        tmp = out / (fname + ".tmp")
        save_file(_state_dict(module), str(tmp), metadata=meta)
        os.replace(tmp, out / fname)
    if ema is None and (out / EMA_FILE).exists():
        (out / EMA_FILE).unlink()
    _write_json(out / NORMALIZER_FILE, policy.normalizer.stats.to_json())
    _write_json(
        out / CONFIG_FILE,
        {
            "format": FORMAT,
            "format_version": FORMAT_VERSION,
            "config": cfg.model_dump(mode="json"),
            "info": info or {},
        },
    )
    return out


def _read_json(path: Path) -> dict[str, Any]:
    if not path.is_file():
        raise CheckpointError(f"checkpoint file {str(path)!r} is missing")
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise CheckpointError(f"cannot read {str(path)!r}: {e}") from e
    if not isinstance(data, dict):
        raise CheckpointError(f"{str(path)!r} does not hold a JSON object")
    return data


def read_checkpoint_config(path: str | Path) -> tuple[PolicyConfig, dict[str, Any]]:
    """(config, info) of a checkpoint directory."""
    root = Path(path)
    if not root.is_dir():
        raise CheckpointError(f"checkpoint directory {str(root)!r} does not exist")
    data = _read_json(root / CONFIG_FILE)
    if data.get("format") != FORMAT or data.get("format_version") != FORMAT_VERSION:
        raise CheckpointError(
            f"{str(root / CONFIG_FILE)!r}: format {data.get('format')!r} v{data.get('format_version')!r}, "
            f"expected {FORMAT!r} v{FORMAT_VERSION}"
        )
    try:
        cfg = config_from_json(data["config"])
    except (KeyError, ConfigError) as e:
        raise CheckpointError(f"{str(root / CONFIG_FILE)!r}: {e}") from e
    return cfg, dict(data.get("info") or {})


def check_compatible(checkpoint: PolicyConfig, expected: PolicyConfig) -> None:
    """Raise ``CheckpointMismatch`` unless the two model architectures are equal."""
    diff = config_diff(checkpoint.model.architecture_dict(), expected.model.architecture_dict())
    if diff:
        shown = "; ".join(diff[:8]) + (f"; (+{len(diff) - 8} more)" if len(diff) > 8 else "")
        raise CheckpointMismatch(
            f"checkpoint config {checkpoint.name!r} does not match the configured {expected.name!r} "
            f"(checkpoint vs configured): {shown}"
        )


def merge_for_serving(checkpoint: PolicyConfig, expected: PolicyConfig | None) -> PolicyConfig:
    """The checkpoint's model and training config with the expected config's name, inference options and DDIM
    step count (the only model field that may differ at serving time)."""
    if expected is None:
        return checkpoint
    check_compatible(checkpoint, expected)
    steps = expected.model.diffusion.num_inference_steps
    model = checkpoint.model.model_copy(
        update={"diffusion": checkpoint.model.diffusion.model_copy(update={"num_inference_steps": steps})}
    )
    return PolicyConfig(name=expected.name, model=model, train=checkpoint.train, inference=expected.inference)


def _load_weights(policy: nn.Module, file: Path, cfg: PolicyConfig) -> None:
    try:
        with safe_open(str(file), framework="pt") as f:
            meta = f.metadata() or {}
        state = load_file(str(file), device="cpu")
    except (
        OSError,
        RuntimeError,
        ValueError,
    ) as e:  # safetensors raises SafetensorError (a RuntimeError) / OSError
        raise CheckpointError(f"cannot read weights {str(file)!r}: {e}") from e
    if meta.get("format") != FORMAT:
        raise CheckpointError(f"{str(file)!r} is not a {FORMAT!r} weights file (metadata {meta})")
    if meta.get("architecture_sha256") != architecture_sha256(cfg):
        raise CheckpointMismatch(f"{str(file)!r} was saved for a different model config than {CONFIG_FILE}")
    own = policy.state_dict()
    missing = sorted(set(own) - set(state))
    unexpected = sorted(set(state) - set(own))
    bad = sorted(k for k in set(own) & set(state) if tuple(own[k].shape) != tuple(state[k].shape))
    if missing or unexpected or bad:

        def few(keys: list[str]) -> str:
            return ", ".join(keys[:5]) + (f" (+{len(keys) - 5} more)" if len(keys) > 5 else "")

        parts = [
            f"{n}: {few(k)}" for n, k in (("missing", missing), ("unexpected", unexpected), ("wrong shape", bad)) if k
        ]
        raise CheckpointError(f"weights {str(file)!r} do not fit the model: " + "; ".join(parts))
    policy.load_state_dict(state, strict=True)


@dataclass
class LoadedCheckpoint:
    config: PolicyConfig
    policy: HommiPolicy
    weights: Literal["ema", "model"]
    path: Path
    info: dict[str, Any] = field(default_factory=dict)


def load_checkpoint(
    path: str | Path,
    *,
    expected: PolicyConfig | None = None,
    weights: WeightsChoice = "auto",
    device: torch.device | str = "cpu",
) -> LoadedCheckpoint:
    """Build the policy from a checkpoint directory (eval mode, on ``device``).

    ``expected``: the config the caller wants; refused with ``CheckpointMismatch`` when the architectures
    differ. ``weights``: ``ema``, ``model``, or ``auto`` (EMA when present).
    """
    root = Path(path)
    ckpt_cfg, info = read_checkpoint_config(root)
    cfg = merge_for_serving(ckpt_cfg, expected)
    try:
        stats = NormalizerStats.from_json(_read_json(root / NORMALIZER_FILE))
        stats.check(cfg.model)
    except (KeyError, TypeError, ValueError) as e:
        raise CheckpointError(f"{str(root / NORMALIZER_FILE)!r}: {e}") from e
    has_ema = (root / EMA_FILE).is_file()
    if weights == "ema" and not has_ema:
        raise CheckpointError(f"weights='ema' requested but {str(root / EMA_FILE)!r} does not exist")
    chosen: Literal["ema", "model"] = "ema" if weights == "ema" or (weights == "auto" and has_ema) else "model"
    file = root / (EMA_FILE if chosen == "ema" else MODEL_FILE)
    if not file.is_file():
        raise CheckpointError(f"checkpoint weights {str(file)!r} are missing")
    policy = HommiPolicy(cfg.model, stats, train=cfg.train, load_encoder_weights=False)
    _load_weights(policy, file, ckpt_cfg)
    return LoadedCheckpoint(config=cfg, policy=policy.to(device).eval(), weights=chosen, path=root, info=info)


__all__ = [
    "CONFIG_FILE",
    "EMA_FILE",
    "MODEL_FILE",
    "NORMALIZER_FILE",
    "CheckpointError",
    "CheckpointMismatch",
    "LoadedCheckpoint",
    "architecture_sha256",
    "check_compatible",
    "config_diff",
    "load_checkpoint",
    "merge_for_serving",
    "read_checkpoint_config",
    "save_checkpoint",
]
