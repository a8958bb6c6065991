"""Odometry-frame observations / actions <-> the model's gripper-centric inputs and outputs (numpy).

The one place where the policy's representation is defined; the backend (inference) and the later training
data pipeline both call it, so they cannot drift apart.

Model inputs of one sample (``observation_to_model``), ``T = T_o`` steps oldest first,
``k = head.num_tokens`` ("raw" = not normalised; the policy normalises):

=========================  ==================  ==============================================================
key                        dtype, shape        meaning
=========================  ==================  ==============================================================
``rgb/<camera>``           uint8 (T, H, W, 3)  every camera of ``ModelConfig.cameras``, at its configured size
``head_patch_index``       int64 (T, k)        points3d: selected patch of the g x g grid (raster order)
``head_points``            float32 (T, k, 3)   points3d: the patch's 3D point in the reference frame (m)
``head_keep``              bool (T, k)         points3d: False = masked (no point, arm point, or padding)
``proprio``                float32 (T, P)      ``model_layout.proprio_layout``, reference frame, raw
``action`` (training)      float32 (T_p, D)    ``model_layout.action_layout``, reference frame, raw
=========================  ==================  ==============================================================

The reference frame is the left TCP frame at the latest step. ``collate`` stacks samples into a batch with a
leading batch axis, which is what ``HommiPolicy.compute_loss`` takes (after ``policy.batch_to_tensors``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from common import action_layout as wire
from common.geometry import T_to_pose7, pose7_to_T
from common.schemas import ObservationWindow
from hommi.config import InferenceConfig, ModelConfig
from hommi.representation.frames import (
    change_frame,
    odom_to_ref,
    points_to_frame,
    pose_to_vec9,
    reference_frame,
    vec9_to_pose,
)
from hommi.representation.gaze import held_gaze, look_at_from_head_poses
from hommi.representation.head_points import TokenSelectionCache, head_tokens
from hommi.representation.model_layout import action_layout, proprio_layout


@dataclass(frozen=True)
class OdomObservation:
    """T_o observation steps in the odometry frame (what the policy needs from an ``ObservationWindow``)."""

    rgb: Mapping[str, np.ndarray]  # camera -> (T, H, W, 3) uint8
    T_odom_left: np.ndarray  # (T, 4, 4) left TCP
    T_odom_right: np.ndarray  # (T, 4, 4) right TCP
    T_odom_head: np.ndarray  # (T, 4, 4) head frame (neck-tilt link)
    widths: np.ndarray  # (T, 2) [left, right] gripper openings (m)
    pointmaps: Mapping[str, np.ndarray] = field(default_factory=dict)  # camera -> (T, h, w, 3) camera frame
    T_odom_camera: Mapping[str, np.ndarray] = field(default_factory=dict)  # camera -> (T, 4, 4)

    @property
    def steps(self) -> int:
        return int(self.T_odom_left.shape[0])

    @classmethod
    def from_window(cls, obs: ObservationWindow) -> OdomObservation:
        return cls(
            rgb=dict(obs.rgb),
            T_odom_left=pose7_to_T(obs.ee_left),
            T_odom_right=pose7_to_T(obs.ee_right),
            T_odom_head=pose7_to_T(obs.head_pose),
            widths=np.asarray(obs.gripper_widths, dtype=np.float64),
            pointmaps=dict(obs.pointmaps),
            T_odom_camera={cam: pose7_to_T(p) for cam, p in obs.T_odom_camera.items()},
        )


@dataclass(frozen=True)
class OdomActions:
    """T_p future actions in the odometry frame (training targets, or decoded model outputs)."""

    T_left: np.ndarray  # (T_p, 4, 4)
    T_right: np.ndarray  # (T_p, 4, 4)
    widths: np.ndarray  # (T_p, 2)
    look_at: np.ndarray | None = None  # (T_p, 3), needed for the look_at action space and the wire
    T_head: np.ndarray | None = None  # (T_p, 4, 4), needed for the head_pose action space

    @classmethod
    def from_wire(cls, actions: np.ndarray, T_head: np.ndarray | None = None) -> OdomActions:
        """From wire rows (T_p, 23) (``common.action_layout``), plus head poses for ``head_pose`` models."""
        T_left, T_right, look_at, widths = wire.unpack(actions)
        return cls(T_left=T_left, T_right=T_right, widths=widths, look_at=look_at, T_head=T_head)

    def to_wire(self) -> np.ndarray:
        if self.look_at is None:
            raise ValueError("actions without a look-at point cannot be packed for the wire")
        return wire.pack(self.T_left, self.T_right, self.look_at, self.widths)


# --------------------------------------------------------------------------------------------- observations


def proprio_vector(obs: OdomObservation, T_ref_odom: np.ndarray, cfg: ModelConfig) -> np.ndarray:
    """(T, P) float32 proprioception in the reference frame (``model_layout.proprio_layout``)."""
    parts = [
        pose_to_vec9(change_frame(T_ref_odom, obs.T_odom_left)),
        pose_to_vec9(change_frame(T_ref_odom, obs.T_odom_right)),
    ]
    if cfg.proprio_has_head_pose:
        parts.append(pose_to_vec9(change_frame(T_ref_odom, obs.T_odom_head)))
    parts.append(np.asarray(obs.widths, dtype=np.float64))
    out = np.concatenate(parts, axis=-1).astype(np.float32)
    assert out.shape[-1] == proprio_layout(cfg.proprio_has_head_pose).dim
    return out


def observation_to_model(
    obs: OdomObservation, cfg: ModelConfig, *, cache: TokenSelectionCache | None = None
) -> dict[str, np.ndarray]:
    """Model inputs of one sample (see the module docstring). Shapes are not validated here."""
    T_ref_odom = odom_to_ref(reference_frame(obs.T_odom_left))
    out: dict[str, np.ndarray] = {f"rgb/{cam}": np.asarray(obs.rgb[cam]) for cam in cfg.cameras}
    if cfg.head.mode == "points3d":
        cam = cfg.head.camera
        toks = [
            head_tokens(
                obs.pointmaps[cam][t],
                obs.T_odom_camera[cam][t],
                obs.T_odom_left[t],
                obs.T_odom_right[t],
                T_ref_odom,
                k=cfg.head.num_tokens,
                arm_mask=cfg.head.arm_mask,
                forward_axis=np.asarray(cfg.head.gripper_forward_axis),
                arm_margin_m=cfg.head.arm_mask_margin_m,
                depth_range_m=cfg.head.depth_range_m,
                cache=cache,
            )
            for t in range(obs.steps)
        ]
        out["head_patch_index"] = np.stack([t.patch_index for t in toks])
        out["head_points"] = np.stack([t.points for t in toks])
        out["head_keep"] = np.stack([t.keep for t in toks])
    out["proprio"] = proprio_vector(obs, T_ref_odom, cfg)
    return out


# --------------------------------------------------------------------------------------------- actions


def actions_to_model(actions: OdomActions, T_odom_ref: np.ndarray, cfg: ModelConfig) -> np.ndarray:
    """(T_p, D) float32 model-frame action vectors (``model_layout.action_layout``)."""
    T_ref_odom = odom_to_ref(T_odom_ref)
    parts = [
        pose_to_vec9(change_frame(T_ref_odom, actions.T_left)),
        pose_to_vec9(change_frame(T_ref_odom, actions.T_right)),
    ]
    if cfg.action_space == "look_at":
        if actions.look_at is None:
            raise ValueError("the look_at action space needs look-at points")
        parts.append(points_to_frame(T_ref_odom, actions.look_at))
    elif cfg.action_space == "head_pose":
        if actions.T_head is None:
            raise ValueError("the head_pose action space needs head poses")
        parts.append(pose_to_vec9(change_frame(T_ref_odom, actions.T_head)))
    parts.append(np.asarray(actions.widths, dtype=np.float64))
    out = np.concatenate(parts, axis=-1).astype(np.float32)
    assert out.shape[-1] == action_layout(cfg.action_space).dim
    return out


def actions_from_model(a: np.ndarray, T_odom_ref: np.ndarray, cfg: ModelConfig) -> OdomActions:
    """Decode model-frame vectors (T_p, D) into odometry-frame actions (rotations re-orthonormalised)."""
    lay = action_layout(cfg.action_space)
    a = np.asarray(a, dtype=np.float64)

    def pose(prefix: str) -> np.ndarray:
        v = np.concatenate([a[..., lay.slice(f"{prefix}_pos")], a[..., lay.slice(f"{prefix}_rot6d")]], axis=-1)
        return change_frame(T_odom_ref, vec9_to_pose(v))

    look_at = points_to_frame(T_odom_ref, a[..., lay.slice("look_at")]) if lay.has("look_at") else None
    T_head = pose("head") if lay.has("head_pos") else None
    return OdomActions(
        T_left=pose("left"),
        T_right=pose("right"),
        widths=a[..., lay.slice("widths")].copy(),
        look_at=look_at,
        T_head=T_head,
    )


@dataclass(frozen=True)
class WireActions:
    """Decoded actions (T_p, 23) for the wire, where their look-at points came from, and for ``head_pose``
    models the head poses (T_p, 7) (odometry frame, position + wxyz, the ``RobotState.head_pose`` frame) that
    go out as ``ActionChunk.head_pose`` for the WBC's head task."""

    actions: np.ndarray
    look_at_source: str  # "policy" | "held:head_camera" | "held:head_pose" | "head_pose_action"
    head_pose: np.ndarray | None = None


def model_actions_to_wire(
    a: np.ndarray, obs: OdomObservation, cfg: ModelConfig, inference: InferenceConfig
) -> WireActions:
    """Model-frame vectors (T_p, D) -> odometry-frame wire rows (T_p, 23) float64.

    Look-at column: the prediction (``look_at`` models, ``neck='policy'``); the held gaze (``grippers``
    models, or ``neck='hold'``); or a point ahead of each predicted head pose (``head_pose`` models). A
    ``head_pose`` model also returns its head poses (with ``neck='hold'``: the latest measured one, held).
    """
    T_odom_ref = reference_frame(obs.T_odom_left)
    dec = actions_from_model(a, T_odom_ref, cfg)
    n = dec.T_left.shape[0]
    head_pose = None
    if cfg.action_space == "head_pose":
        if dec.T_head is None:
            raise ValueError("a head_pose model decoded no head poses")
        T_head = dec.T_head if inference.neck == "policy" else np.broadcast_to(obs.T_odom_head[-1], (n, 4, 4))
        head_pose = T_to_pose7(T_head)
    if inference.neck == "hold" or cfg.action_space == "grippers":
        cam = obs.T_odom_camera.get(cfg.head.camera)
        point, src = held_gaze(obs.T_odom_head, cam, inference.gaze)
        look_at, source = np.broadcast_to(point, (n, 3)).copy(), f"held:{src}"
    elif dec.T_head is not None and cfg.action_space == "head_pose":
        look_at, source = look_at_from_head_poses(dec.T_head, inference.gaze), "head_pose_action"
    elif dec.look_at is not None:
        look_at, source = dec.look_at, "policy"
    else:
        raise ValueError(f"a {cfg.action_space} model decoded no look-at points")
    return WireActions(wire.pack(dec.T_left, dec.T_right, look_at, dec.widths), source, head_pose)


# --------------------------------------------------------------------------------------------- training sampl


def make_training_sample(obs: OdomObservation, actions: OdomActions, cfg: ModelConfig) -> dict[str, np.ndarray]:
    """Model inputs plus the ``action`` target of one sample (both in the sample's reference frame)."""
    sample = observation_to_model(obs, cfg)
    sample["action"] = actions_to_model(actions, reference_frame(obs.T_odom_left), cfg)
    return sample


def collate(samples: Sequence[Mapping[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """Stack samples (same keys) along a new leading batch axis."""
    if not samples:
        raise ValueError("cannot collate an empty list of samples")
    keys = samples[0].keys()
    for i, s in enumerate(samples):
        if s.keys() != keys:
            raise ValueError(f"sample {i} has keys {sorted(s)}, sample 0 has {sorted(keys)}")
    return {k: np.stack([np.asarray(s[k]) for s in samples]) for k in keys}


__all__ = [
    "OdomActions",
    "OdomObservation",
    "WireActions",
    "actions_from_model",
    "actions_to_model",
    "collate",
    "make_training_sample",
    "model_actions_to_wire",
    "observation_to_model",
    "proprio_vector",
]
