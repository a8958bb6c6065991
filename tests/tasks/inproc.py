"""The expert's plan driving the WBC and the physics sim in one process (no zenoh, no cameras): the fast way to
check that a scene is physically solvable. Targets are made as the bridge makes them: every 100 ms, the plan
sampled 100 ms ahead, held for 100 ms."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from common import action_layout as al
from common.geometry import T_to_pose7
from common.schemas import WbcTarget
from evaluation.closed_loop import in_contact
from services.sim.config import CameraConfig, CamerasConfig, JointServoConfig, SimConfig
from services.sim.plant import SimPlant
from services.wbc.config import WbcConfig
from services.wbc.controller import WholeBodyController
from tasks import get_task

TARGET_NS = 100_000_000


@dataclass
class InprocRun:
    success: bool
    t_success_s: float | None
    collisions: int
    collision_steps: int
    track_mm: list[float] = field(default_factory=list)  # at target due times, no object contact, not holding
    track_t_s: list[float] = field(default_factory=list)  # when each track_mm sample was taken (s from the start)
    phases: list[tuple[float, str]] = field(default_factory=list)
    detail: dict[str, float] = field(default_factory=dict)
    plant: SimPlant | None = None
    trace: list[dict[str, object]] = field(default_factory=list)  # every 0.5 s: time, phase, base, cloth, contact


def run_expert(
    scene: str,
    seed: int,
    preset: str | None = None,
    max_s: float | None = None,
    trace: bool = False,
    posture: str = "reach",
    wbc: dict[str, object] | None = None,
    on_step: Callable[[int, SimPlant], None] | None = None,
) -> InprocRun:
    off = CameraConfig(enabled=False)
    cams = CamerasConfig(head=off, wrist_left=off, wrist_right=off)
    plant = SimPlant(SimConfig(scene=scene, seed=seed, cameras=cams, joints=JointServoConfig(initial_posture=posture)))
    task = get_task(scene)
    ctrl = WholeBodyController(WbcConfig(preset=preset or scene, **(wbc or {})))
    t0 = plant.t_ns
    plan = task.expert_plan(plant.initial_state, t0 + 500_000_000)
    end_ns = t0 + int((max_s or task.TIMEOUT_S) * 1e9)
    seq = 0
    run = InprocRun(False, None, 0, 0)
    due: list[tuple[int, WbcTarget]] = []
    last_phase = ""
    last_contact: int | None = None
    while plant.t_ns < end_ns:
        t = plant.t_ns
        if (t - t0) % TARGET_NS == 0:
            seq += 1
            a = plan.sample(np.array([t + TARGET_NS]))[0]
            T_l, T_r, look, w = al.unpack(a)
            tgt = WbcTarget(
                seq=seq,
                start_ns=t,
                duration_ns=TARGET_NS,
                ee_left=T_to_pose7(T_l),
                ee_right=T_to_pose7(T_r),
                look_at=look,
                gripper_widths=np.clip(w, 0, None),
            )
            ctrl.set_target(tgt, received_ns=t)
            due.append((t + TARGET_NS, tgt))
            ph = plan.phase_at(t)
            if ph != last_phase:
                run.phases.append(((t - t0) / 1e9, ph))
                last_phase = ph
        st = plant.state()
        if plant.contacts.object_now or plant.contacts.furniture_now:
            last_contact = t
        while due and due[0][0] <= t:
            _, tg = due.pop(0)
            if not in_contact(t, last_contact) and not tg.hold:
                e = max(
                    np.linalg.norm(st.ee_left[:3] - tg.ee_left[:3]), np.linalg.norm(st.ee_right[:3] - tg.ee_right[:3])
                )
                run.track_mm.append(1e3 * float(e))
                run.track_t_s.append((t - t0) / 1e9)
        cmd = ctrl.step(st, t)
        plant.step(cmd)
        if on_step is not None:
            on_step(plant.t_ns - t0, plant)
        if trace and (plant.t_ns - t0) % 500_000_000 == 0:
            c = plant.contacts
            pair = c.last_pair
            names = (
                [plant.model.geom(g).name or f"#{g}:{plant.model.body(plant.model.geom_bodyid[g]).name}" for g in pair]
                if pair
                else []
            )
            ss = plant.scene_state()
            run.trace.append(
                {
                    "t": round((plant.t_ns - t0) / 1e9, 1),
                    "phase": plan.phase_at(plant.t_ns),
                    "base": np.round(plant.base_pose()[:2], 3).tolist(),
                    "yaw": round(float(2 * np.arctan2(plant.base_pose()[6], plant.base_pose()[3])), 2),
                    "furn": c.furniture_now,
                    "obj": c.object_now,
                    "pair": names,
                    "err_mm": round(ctrl.last_info.pos_err_mm, 1) if ctrl.last_info else None,
                    "objs": {k: np.round(v[:3], 3).tolist() for k, v in ss.poses.items() if not k.startswith("robot")},
                    "w": np.round(plant.gripper_widths(), 3).tolist(),
                }
            )
            c.last_pair = None
        if (plant.t_ns - t0) % TARGET_NS == 0:
            v = plant.evaluate()
            if v.success and run.t_success_s is None:
                run.t_success_s = (plant.t_ns - t0) / 1e9
                run.success = True
                run.detail = v.detail
                break
            run.detail = v.detail
    run.collisions = plant.contacts.collisions
    run.collision_steps = plant.contacts.collision_steps
    run.plant = plant
    return run
