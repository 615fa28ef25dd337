"""N envs on C MuJoCo stepped as one: the task math (envs/task.py and its task's) batched, physics per env.

numpy costs ~1 us a call whatever the array size, and a step of the task makes ~150 calls: for one
env that is several times its physics. Here each call covers all N envs, so the task's share of a
step shrinks as 1 / N while mj_step (and a few reads of its results) stays per env. This is the one
definition of the Gymnasium step on C MuJoCo: `TwoWheelGymEnv` is its N = 1 view, train/'s SB3 VecEnv
the N > 1 one. Each env draws from its own numpy Generator (`rngs`), as a Gymnasium env would.
"""

from __future__ import annotations

import copy
import functools
import itertools
from collections.abc import Sequence

import gymnasium
import mujoco
import numpy as np

from . import randomize, task, tasks, terrain, transition
from .config import EnvConfig

# C MuJoCo resets the data itself when it meets NaN/Inf (and warns): the step counts that as a blow-up.
_W = mujoco.mjtWarning
_BLOWUP_WARNINGS = [int(w) for w in (_W.mjWARN_BADQPOS, _W.mjWARN_BADQVEL, _W.mjWARN_BADQACC)]
# The per-env state, row i belonging to env i (what a VecEnv's get_attr/set_attr reach).
PER_ENV = (
    "models", "datas", "rngs", "qpos", "qvel", "down", "command", "pos_ref", "yaw_ref", "axle_xy",
    "travel_error", "last_action", "ctrl_queue", "noise_scale", "obs_offset", "latency", "countdown",
)  # fmt: skip


def spaces() -> tuple[gymnasium.spaces.Box, gymnasium.spaces.Box]:
    """(observation space, action space) of one env (fresh objects: spaces carry their own rng)."""
    obs = gymnasium.spaces.Box(-task.OBS_BOUND, task.OBS_BOUND, (task.OBS_SIZE,), np.float32)
    return obs, gymnasium.spaces.Box(-1.0, 1.0, (len(task.ACTIONS),), np.float32)


@functools.cache
def _delay_runs(latency: int, substeps: int) -> tuple[tuple[int, int], ...]:
    """((delay line index, physics steps), ...) of one control period: task.delay_index in runs."""
    index = task.delay_index(np, latency, np.arange(substeps), substeps).tolist()
    return tuple((k, len(list(run))) for k, run in itertools.groupby(index))


def split_info(info: dict[str, np.ndarray]) -> list[dict]:
    """A step's batched info as one dict per env: floats per reward term, bool nonfinite, torque [2]."""
    keys = [k for k in info if k.startswith("reward/")]
    rows = np.stack([info[k] for k in keys], axis=1).tolist()
    return [
        {**dict(zip(keys, row)), "nonfinite": bad, "torque": torque}
        for row, bad, torque in zip(rows, info["nonfinite"].tolist(), info["torque"])
    ]


class CpuBatch:
    """N envs of one resolved env config: private MjModels (randomization writes them), MjDatas, state."""

    def __init__(self, cfg: EnvConfig, n: int):
        self.cfg, self.n, self.task = cfg, n, tasks.get(cfg.task)
        base = terrain.model_for(cfg)
        self.models = [copy.deepcopy(base) for _ in range(n)]
        self.datas = [mujoco.MjData(m) for m in self.models]
        # Each MjData's arrays the step reads and writes, looked up once (each lookup costs a view)
        self._views = [(d.ctrl, d.qpos, d.qvel, d.actuator_force) for d in self.datas]
        self.rngs = [np.random.default_rng() for _ in range(n)]
        self.spec = task.TaskSpec.build(cfg, base)
        self._nominal = randomize.nominal(base)
        self._g = float(np.linalg.norm(base.opt.gravity))
        # Copies of every MjData's qpos, qvel after the last step or reset (the MjData stay the truth).
        self.qpos, self.qvel = np.zeros((n, base.nq)), np.zeros((n, base.nv))
        self.down = np.tile([0.0, 0.0, -1.0], (n, 1))  # unit gravity direction (tilted on a slope)
        self.command = np.zeros((n, 3))
        self.pos_ref, self.yaw_ref = np.zeros(n), np.zeros(n)
        self.axle_xy, self.travel_error = np.zeros((n, 2)), np.zeros(n)  # the reward's true travel
        self.last_action = np.zeros((n, len(task.ACTIONS)))
        self.ctrl_queue = np.zeros((n, self.spec.delay_periods, base.nu))  # newest first
        self.noise_scale, self.obs_offset = np.ones(n), np.zeros((n, task.OBS_SIZE))  # sensor errors
        self.latency = np.zeros(n, int)  # physics substeps each env applies its action late
        self.countdown = np.full((n, 2), -1)  # control steps to the next push, command resample (-1: off)
        self._warnings = np.zeros((n, len(self.datas[0].warning)), int)  # MjData.warning.number

    def _countdown(self, rng: np.random.Generator, period: int) -> int:
        """Steps until the next event, U(0.5, 1.5) x period (-1: events off)."""
        return int(rng.integers(period // 2, period + period // 2 + 1)) if period else -1

    def reset(self, idx: Sequence[int], options: Sequence[dict | None] | None = None) -> np.ndarray:
        """New episodes for envs `idx` -> their obs [len(idx), OBS_SIZE].

        options[j] (for env idx[j]) may fix `start`, `model` (uniform draws) and `command` (eval); every
        draw is made either way, so an env's random stream does not depend on the options.
        """
        idx = np.asarray(idx, int)
        k, spec = len(idx), self.spec
        start, model_u = np.empty((k, task.RESET_UNIFORMS)), np.empty((k, randomize.UNIFORMS))
        cmd_u, noise = np.empty((k, task.COMMAND_UNIFORMS)), np.empty((k, task.OBS_SIZE))
        fixed = {}
        for j, (i, opt) in enumerate(zip(idx, options or [None] * k, strict=True)):
            rng, opt = self.rngs[i], opt or {}
            start[j] = opt.get("start", rng.uniform(size=task.RESET_UNIFORMS))
            model_u[j] = opt.get("model", rng.uniform(size=randomize.UNIFORMS))
            cmd_u[j] = rng.uniform(size=task.COMMAND_UNIFORMS)
            if "command" in opt:
                fixed[j] = opt["command"]
            self.countdown[i] = [self._countdown(rng, p) for p in (spec.push_steps, spec.command_steps)]
            rng.standard_normal(out=noise[j])
        command = self.task.sample_command(np, spec, cmd_u)
        for j, value in fixed.items():
            command[j] = value
        down = randomize.down(np, self.cfg, model_u)
        m0 = self.models[0]
        qpos, qvel, leg, latency = task.reset_state(np, spec, m0.nq, m0.nv, m0.qpos0, start, down)
        fields = randomize.randomized(np, m0, self._nominal, self.cfg, model_u)
        for j, i in enumerate(idx):
            m, d = self.models[i], self.datas[i]
            for name, value in fields.items():  # a field no draw changed is the nominal one, unbatched
                getattr(m, name)[:] = value if value is self._nominal[name] else value[j]
            m.opt.gravity[:] = self._g * down[j]
            mujoco.mj_resetData(m, d)
            d.qpos[:], d.qvel[:] = qpos[j], qvel[j]
            mujoco.mj_forward(m, d)
        carry, obs = transition.start(np, spec, qpos, qvel, down, command, leg, noise, model_u)
        self.qpos[idx], self.qvel[idx], self.down[idx] = qpos, qvel, down
        for name, value in carry._asdict().items():
            getattr(self, name)[idx] = value
        self.latency[idx] = latency
        self._warnings[idx] = 0  # mj_resetData clears them
        return obs.astype(np.float32)

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict]:
        """One control period of every env: (obs [N, OBS_SIZE], reward [N], terminated [N], info).

        info: `reward/<term>` [N] (scaled), `nonfinite` [N] (the physics blew up), `torque` [N, 2].
        """
        spec, n = self.spec, self.n
        actions = np.asarray(actions, dtype=np.float64).reshape(n, len(task.ACTIONS))
        ctrl = task.action_to_ctrl(np, spec, actions)
        force, warnings = np.empty((n, self.models[0].nu)), np.empty_like(self._warnings)
        rows = zip(self.models, self.datas, self._views, self.latency.tolist(), self.ctrl_queue, ctrl)
        for i, (m, d, (d_ctrl, d_qpos, d_qvel, d_force), late, queue, new) in enumerate(rows):
            for k, count in _delay_runs(late, spec.substeps):
                d_ctrl[:] = queue[k - 1] if k else new
                mujoco.mj_step(m, d, count)
            self.qpos[i], self.qvel[i], force[i], warnings[i] = d_qpos, d_qvel, d_force, d.warning.number
        self._events()
        blowups = (warnings != self._warnings)[:, _BLOWUP_WARNINGS].any(axis=1)
        self._warnings = warnings
        finite = ~blowups & np.isfinite(self.qpos).all(axis=1) & np.isfinite(self.qvel).all(axis=1)
        noise = np.empty((n, task.OBS_SIZE))
        for rng, row in zip(self.rngs, noise):
            rng.standard_normal(out=row)
        carry = transition.Carry(*(getattr(self, name) for name in transition.Carry._fields))
        physics = transition.Simulated(self.qpos, self.qvel, self.down, actions, ctrl, finite, noise)
        out = transition.step(np, spec, carry, physics)
        for name, value in out.carry._asdict().items():
            setattr(self, name, value)
        info = {**out.terms, "nonfinite": ~finite, "torque": force[:, spec.layout.wheel_act]}
        obs = out.obs
        obs[~finite] = 0.0  # a blown-up env ends its episode; its observation carries nothing
        return obs.astype(np.float32), out.reward, out.fell, info

    def _events(self) -> None:
        """Pushes (a velocity kick to the base, random horizontal direction) and command resamples."""
        due = self.countdown == 0
        self.countdown -= 1
        if not due.any():  # the usual step: one check for both events of every env
            return
        for i in np.flatnonzero(due[:, 0]):
            rng, d = self.rngs[i], self.datas[i]
            angle = rng.uniform(0, 2 * np.pi)
            d.qvel[:2] += rng.uniform(0, self.cfg.push_speed) * np.array([np.cos(angle), np.sin(angle)])
            self.qvel[i] = d.qvel
            self.countdown[i, 0] = self._countdown(rng, self.spec.push_steps)
        for i in np.flatnonzero(due[:, 1]):
            rng = self.rngs[i]
            self.command[i] = self.task.sample_command(np, self.spec, rng.uniform(size=task.COMMAND_UNIFORMS))
            self.countdown[i, 1] = self._countdown(rng, self.spec.command_steps)
