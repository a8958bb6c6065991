"""The scripted expert: solves the sim's task from privileged state, as a normal policy backend.

Each window must carry the sim's ``SceneObjects`` (``ObservationWindow.privileged``; the bridge adds them with
``exec_bridge.privileged: true``, and this backend's metadata asks for them). The actions are a pure function of
the window: the task's whole-episode plan (``tasks.<scene>.expert_plan``) is built from the scene as it was at the
episode's start (``SceneObjects.initial``, the same in every window of an episode) and sampled at
``anchor + (i+1) dt``; it starts half a second into the episode (in real time: at the first window, if the policy
came up later than that). The plan is memoised per (scene, seed, episode, start time), so a recorded window replays
to the same chunk, and overlapping chunks agree exactly; so are its sampled rows, by robot time (consecutive 10 Hz
windows share 30 of their 32 action times: each row is computed once, and a row is a pure function of its time).
The same 23-D chunks as any policy go out, so the expert exercises the whole pipeline and is the upper bound of an
evaluation.
"""

from __future__ import annotations

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from common.errors import ConfigError, PolicyError
from common.schemas import PRIVILEGED_INPUT, ObservationWindow, SceneObjects
from services.policy_server.backend import BackendMeta
from tasks import TASKS, get_task
from tasks.plan import HandEyePlan
from tasks.scene_state import SceneState


class ExpertOptions(BaseModel):
    model_config = ConfigDict(extra="forbid")

    model_id: str = "expert-v1"
    scene: str | None = Field(default=None, description="refuse windows of another scene; None = any task scene")
    horizon: int = Field(default=32, gt=0)
    dt_ms: float = Field(default=50.0, gt=0)
    start_delay_s: float = Field(default=0.5, ge=0, description="the plan starts this long after the episode")


class ExpertBackend:
    def __init__(self, opts: ExpertOptions) -> None:
        if opts.scene is not None and opts.scene not in TASKS:
            raise ConfigError(f"expert: unknown scene {opts.scene!r}; valid: {', '.join(TASKS)}")
        self.opts = opts
        self._meta = BackendMeta(
            model_id=opts.model_id,
            dt_ns=int(opts.dt_ms * 1e6),
            action_horizon=opts.horizon,
            obs_spec={PRIVILEGED_INPUT: (1,)},
        )
        self._plans: dict[tuple[str, int, int, int], HandEyePlan] = {}
        self._rows: dict[int, np.ndarray] = {}  # the current plan's actions by robot time (ns), read-only

    @property
    def meta(self) -> BackendMeta:
        return self._meta

    def warmup(self) -> None:
        return None

    def reset(self) -> None:
        self._plans.clear()
        self._rows.clear()

    def plan_for(self, objects: SceneObjects, anchor_ns: int) -> HandEyePlan:
        """The episode's plan; it starts ``start_delay_s`` after the episode, or at the first window's anchor if
        that is later (real time: the policy came up after the sim started; in lockstep it never is)."""
        key = (objects.scene, objects.seed, objects.episode, objects.episode_start_ns)
        plan = self._plans.get(key)
        if plan is None:
            if objects.scene not in TASKS:
                raise PolicyError(f"expert: scene {objects.scene!r} has no task; valid: {', '.join(TASKS)}")
            if self.opts.scene is not None and objects.scene != self.opts.scene:
                raise PolicyError(f"expert configured for {self.opts.scene!r} got a window of {objects.scene!r}")
            ini = objects.initial
            state = SceneState(dict(ini.poses), dict(ini.joints), dict(ini.speeds))
            t0 = max(objects.episode_start_ns + int(self.opts.start_delay_s * 1e9), anchor_ns)
            try:
                plan = get_task(objects.scene).expert_plan(state, t0)
            except (KeyError, ValueError) as e:
                raise PolicyError(f"expert: no plan for {objects.scene} seed {objects.seed}: {e}") from e
            self._plans = {key: plan}  # one episode at a time
            self._rows.clear()
        return plan

    def infer(self, obs: ObservationWindow) -> np.ndarray:
        if not obs.privileged:
            raise PolicyError("expert: the window has no privileged sim state (exec_bridge.privileged: true)")
        plan = self.plan_for(obs.privileged[-1], obs.anchor_ns)
        times = obs.anchor_ns + np.arange(1, self.opts.horizon + 1, dtype=np.int64) * self._meta.dt_ns
        return self._sample(plan, times)

    def _sample(self, plan: HandEyePlan, times: np.ndarray) -> np.ndarray:
        """``plan.sample(times)``, each row computed once per plan (``HandEyePlan.sample`` is row by row, so a
        cached row is bit for bit the row it would compute again)."""
        rows = self._rows
        ts = times.tolist()
        missing = [t for t in ts if t not in rows]
        if missing:
            for t, row in zip(missing, plan.sample(np.array(missing, dtype=np.int64)), strict=True):
                row.setflags(write=False)
                rows[t] = row
        out = np.stack([rows[t] for t in ts])
        if len(rows) > 4 * len(ts):  # forget the rows before this window (windows move forward in time)
            for t in [t for t in rows if t < ts[0]]:
                del rows[t]
        return out


def make_backend(options: dict[str, object]) -> ExpertBackend:
    return ExpertBackend(ExpertOptions.model_validate(options))
