"""The Gymnasium env on C MuJoCo: the same task definitions (envs/task.py) as the MJX env, in numpy."""

from __future__ import annotations

import copy

import gymnasium
import mujoco
import numpy as np

import envs
from envs import randomize, task, terrain

_BLOWUP_WARNINGS = (
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADQVEL,
    mujoco.mjtWarning.mjWARN_BADQACC,
)


class TwoWheelGymEnv(gymnasium.Env):
    """`TwoWheel-Balance-v0` / `TwoWheel-Drive-v0`; `**overrides` change the task's env config."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}

    def __init__(self, task_name: str = "balance", render_mode: str | None = None, **overrides):
        self.cfg = envs.resolve_config(task_name, overrides)
        # private: randomization writes into it
        self.model = copy.deepcopy(terrain.model_for(self.cfg))
        self.data = mujoco.MjData(self.model)
        self.task_spec = task.TaskSpec.build(self.cfg, self.model)
        self._nominal = randomize.nominal(self.model)
        self._g = float(np.linalg.norm(self.model.opt.gravity))
        self.down = np.array([0.0, 0.0, -1.0])
        dt = self.cfg["ctrl_dt"]
        self._push_steps = round(self.cfg["push_interval_s"] / dt) if self.cfg["push_interval_s"] else 0
        self._cmd_steps = round(self.cfg["command_resample_s"] / dt)
        self.metadata = {**self.metadata, "render_fps": round(1 / dt)}
        self.render_mode = render_mode
        self._renderer = None
        self.observation_space = gymnasium.spaces.Box(-np.inf, np.inf, (task.OBS_SIZE,), np.float32)
        self.action_space = gymnasium.spaces.Box(-1.0, 1.0, (len(task.ACTIONS),), np.float32)

    def _countdown(self, period: int) -> int:
        return int(self.np_random.integers(period // 2, period + period // 2 + 1)) if period else -1

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Random episode; `options` may fix `start`, `model` (uniform draws) and `command` (eval)."""
        super().reset(seed=seed)
        rng = self.np_random
        options = options or {}
        start = options.get("start", rng.uniform(size=task.RESET_UNIFORMS))
        model_u = options.get("model", rng.uniform(size=randomize.UNIFORMS))
        command = options.get(
            "command", task.sample_command(np, self.task_spec, rng.uniform(size=task.COMMAND_UNIFORMS))
        )
        model_u = np.asarray(model_u)
        fields = randomize.randomized(np, self.model, self._nominal, self.cfg, model_u)
        for name, value in fields.items():
            getattr(self.model, name)[:] = value
        self.down = np.asarray(randomize.down(np, self.cfg, model_u), np.float64)
        self.model.opt.gravity[:] = self._g * self.down
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        qpos, qvel, leg, latency = task.reset_state(
            np, self.task_spec, m.nq, m.nv, m.qpos0.copy(), np.asarray(start), self.down
        )
        d.qpos[:], d.qvel[:] = qpos, qvel
        self.command = np.array(task.first_command(np, self.task_spec, np.asarray(command), leg), np.float64)
        self.pos_ref = 0.0
        reading = task.read(np, self.task_spec, qpos, qvel, self.down)
        self.yaw_ref = float(reading.yaw)
        self.last_action = np.zeros(len(task.ACTIONS))
        self.last_action[2:] = (leg - self.task_spec.leg_mid) / self.task_spec.leg_half
        self.last_ctrl = task.action_to_ctrl(np, self.task_spec, self.last_action)
        self.latency = int(latency)
        self.push_countdown = self._countdown(self._push_steps)
        self.command_countdown = self._countdown(self._cmd_steps)
        mujoco.mj_forward(m, d)
        return self._observe(reading), {"command": self.command.copy()}

    def _observe(self, reading) -> np.ndarray:
        noise = self.np_random.standard_normal(task.OBS_SIZE)
        obs = task.observe(
            np,
            self.task_spec,
            reading,
            self.data.qpos,
            self.data.qvel,
            self.command,
            self.pos_ref,
            self.yaw_ref,
            self.last_action,
            noise,
        )
        return obs.astype(np.float32)

    def step(self, action):
        action = np.asarray(action, dtype=np.float64)
        m, d = self.model, self.data
        ctrl = task.action_to_ctrl(np, self.task_spec, action)
        blowups = self._blowups()
        for i in range(self.task_spec.substeps):
            d.ctrl[:] = self.last_ctrl if i < self.latency else ctrl
            mujoco.mj_step(m, d)
        if self.push_countdown == 0:
            angle = self.np_random.uniform(0, 2 * np.pi)
            d.qvel[:2] += self.np_random.uniform(0, self.cfg["push_speed"]) * np.array(
                [np.cos(angle), np.sin(angle)]
            )
            self.push_countdown = self._countdown(self._push_steps)
        else:
            self.push_countdown -= 1
        if self.command_countdown == 0:
            self.command = task.sample_command(
                np, self.task_spec, self.np_random.uniform(size=task.COMMAND_UNIFORMS)
            )
            self.command_countdown = self._countdown(self._cmd_steps)
        else:
            self.command_countdown -= 1
        self.pos_ref, self.yaw_ref = task.references(
            np, self.task_spec, self.pos_ref, self.yaw_ref, self.command
        )
        # C MuJoCo resets the data itself when it meets NaN/Inf (and warns): count that as a blow-up too
        finite = self._blowups() == blowups and bool(np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all())
        reading = task.read(np, self.task_spec, d.qpos, d.qvel, self.down)
        fell = (not finite) or bool(task.fallen(np, self.task_spec, reading))
        terms = task.reward_terms(
            np,
            self.task_spec,
            reading,
            d.qpos,
            d.qvel,
            self.command,
            self.pos_ref,
            self.yaw_ref,
            action,
            self.last_action,
            fell,
        )
        scales = self.cfg["reward_scales"]
        info = {f"reward/{k}": float(scales[k] * v) for k, v in terms.items()}
        reward = sum(info.values()) if finite else -scales["fall"]
        info["nonfinite"] = not finite
        info["torque"] = d.actuator_force[self.task_spec.layout.wheel_act].copy()
        self.last_action = np.clip(action, -1.0, 1.0)
        self.last_ctrl = ctrl
        obs = self._observe(reading) if finite else np.zeros(task.OBS_SIZE, np.float32)
        return obs, float(reward), fell, False, info

    def _blowups(self) -> int:
        """How often C MuJoCo has met bad qpos/qvel/qacc (and reset the data) so far."""
        return sum(int(self.data.warning[w].number) for w in _BLOWUP_WARNINGS)

    def render(self):
        if self._renderer is None:
            self._renderer = mujoco.Renderer(self.model, 480, 640)
        self._renderer.update_scene(self.data, camera="track")
        return self._renderer.render()

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
