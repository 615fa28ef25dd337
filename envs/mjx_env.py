"""The MJX environment: brax's `Env` API over mujoco.mjx, jit- and vmap-able.

One env = one robot. Each episode draws its own start, command, latency and model parameters
(envs/randomize.py); they live in `state.info`, so a vmapped batch is a batch of differently
randomized robots, and `wrappers.wrap_for_training` resets finished episodes with fresh draws.

Under brax's own wrapping (`brax.envs.training.wrap`, ppo.train's default) a finished episode's
physics and observation go back to the episode's first ones while `state.info` stays as it was;
so the env keeps its first carry in `info["first"]` and takes it back on an episode's first step
(brax's EpisodeWrapper counts `info["steps"]` from 0), and every carried field restarts too.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from brax.envs.base import Env, State
from mujoco import mjx

from . import randomize, task, tasks, terrain, transition
from .config import EnvConfig


class TwoWheelEnv(Env):
    """A registered task on MJX; `config` is a resolved env config (envs.resolve_config)."""

    def __init__(self, config: EnvConfig, model: mujoco.MjModel | None = None):
        self.cfg = config
        self.task = tasks.get(config.task)
        self.mj_model = model if model is not None else terrain.model_for(config)
        self.spec = task.TaskSpec.build(config, self.mj_model)
        self.mjx_model = mjx.put_model(self.mj_model)
        self._data0 = mjx.make_data(self.mj_model)
        self._nominal = {k: jnp.asarray(v) for k, v in randomize.nominal(self.mj_model).items()}
        self._g = float(np.linalg.norm(self.mj_model.opt.gravity))

    @property
    def observation_size(self) -> int:
        return task.OBS_SIZE

    @property
    def action_size(self) -> int:
        return len(task.ACTIONS)

    @property
    def backend(self) -> str:
        return "mjx"

    def _countdown(self, rng, period: int):
        """Steps until the next event, U(0.5, 1.5) x period (0 if events are off)."""
        if period == 0:
            return jnp.int32(-1)
        return jax.random.randint(rng, (), period // 2, period + period // 2 + 1)

    def reset(self, rng: jax.Array) -> State:
        rng, k_start, k_cmd, k_model = jax.random.split(rng, 4)
        return self.reset_with(
            rng,
            jax.random.uniform(k_start, (task.RESET_UNIFORMS,)),
            jax.random.uniform(k_model, (randomize.UNIFORMS,)),
            self.task.sample_command(jnp, self.spec, jax.random.uniform(k_cmd, (task.COMMAND_UNIFORMS,))),
        )

    def reset_with(self, rng: jax.Array, start: jax.Array, model_u: jax.Array, command: jax.Array) -> State:
        """Reset to a chosen start (task.reset_state's uniforms), model draw and command (eval)."""
        rng, k_push, k_resample, k_noise = jax.random.split(rng, 4)
        m, spec = self.mj_model, self.spec
        down = randomize.down(jnp, self.cfg, model_u)
        qpos, qvel, leg, latency = task.reset_state(jnp, spec, m.nq, m.nv, jnp.asarray(m.qpos0), start, down)
        noise = jax.random.normal(k_noise, (task.OBS_SIZE,))
        carry, obs = transition.start(jnp, spec, qpos, qvel, down, command, leg, noise, model_u)
        episode = {
            **carry._asdict(),
            "push_countdown": self._countdown(k_push, spec.push_steps),
            "command_countdown": self._countdown(k_resample, spec.command_steps),
        }
        info = {
            "rng": rng,
            **episode,
            "first": episode,  # what an episode's first step takes back (module docstring)
            "latency": latency.astype(jnp.int32),
            "model": randomize.randomized(jnp, m, self._nominal, self.cfg, model_u),
            "model_u": model_u,  # the draw itself, for a privileged critic (wrappers.PrivilegedObs)
            "down": down,  # unit gravity direction (tilted on a slope)
        }
        zero = jnp.float32(0.0)
        metrics = {f"reward/{k}": zero for k in self.cfg.reward_scales}
        metrics["nonfinite"] = zero
        return State(self._data0.replace(qpos=qpos, qvel=qvel), obs, zero, zero, metrics, info)

    def step(self, state: State, action: jax.Array) -> State:
        info, spec = restart_episode(dict(state.info), "first"), self.spec
        # one key per draw, and a fresh one to carry on with
        rng, k_push, k_angle, k_push_next, k_cmd, k_cmd_next, k_noise = jax.random.split(info["rng"], 7)
        model = self.mjx_model.replace(**info["model"])
        model = model.replace(opt=model.opt.replace(gravity=self._g * info["down"]))
        ctrl = task.action_to_ctrl(jnp, spec, action)

        # the delay line: the new command, then (when late) the ones still waiting in it
        line = jnp.concatenate([ctrl[None], info["ctrl_queue"]])

        def substep(data, i):
            data = data.replace(ctrl=line[task.delay_index(jnp, info["latency"], i, spec.substeps)])
            return mjx.step(model, data), None

        data, _ = jax.lax.scan(substep, state.pipeline_state, jnp.arange(spec.substeps))

        if spec.push_steps:  # a velocity kick to the base, in a random horizontal direction
            push_now = info["push_countdown"] == 0
            angle = jax.random.uniform(k_angle, (), maxval=2 * jnp.pi)
            size = jax.random.uniform(k_push, (), maxval=self.cfg.push_speed)
            kick = jnp.where(push_now, size, 0.0) * jnp.stack([jnp.cos(angle), jnp.sin(angle)])
            data = data.replace(qvel=data.qvel.at[:2].add(kick))
            info["push_countdown"] = jnp.where(
                push_now, self._countdown(k_push_next, spec.push_steps), info["push_countdown"] - 1
            )
        if spec.command_steps:
            resample = info["command_countdown"] == 0
            new_cmd = self.task.sample_command(jnp, spec, jax.random.uniform(k_cmd, (task.COMMAND_UNIFORMS,)))
            info["command"] = jnp.where(resample, new_cmd, info["command"])
            info["command_countdown"] = jnp.where(
                resample, self._countdown(k_cmd_next, spec.command_steps), info["command_countdown"] - 1
            )

        finite = jnp.isfinite(data.qpos).all() & jnp.isfinite(data.qvel).all()
        # A blown-up env ends its episode; its state is replaced by the next reset.
        data = jax.tree.map(lambda new, old: jnp.where(finite, new, old), data, state.pipeline_state)
        carry = transition.Carry(**{k: info[k] for k in transition.Carry._fields})
        noise = jax.random.normal(k_noise, (task.OBS_SIZE,))
        physics = transition.Simulated(data.qpos, data.qvel, info["down"], action, ctrl, finite, noise)
        out = transition.step(jnp, spec, carry, physics)
        info.update(out.carry._asdict(), rng=rng)
        # Keep keys that wrappers added (brax's EvalWrapper puts 'reward' in at reset).
        metrics = {**state.metrics, **out.terms, "nonfinite": (~finite).astype(jnp.float32)}
        return state.replace(
            pipeline_state=data,
            obs=out.obs,
            reward=out.reward,
            done=out.fell.astype(jnp.float32),
            metrics=metrics,
            info=info,
        )


def restart_episode(info: dict, key: str) -> dict:
    """`info` with the fields in `info[key]` taken back from it on an episode's first step.

    brax's EpisodeWrapper counts `info["steps"]` from 0 in each episode; outside it (a bare env)
    nothing is restarted: the caller resets.
    """
    if "steps" not in info:
        return info
    first = info["steps"] == 0
    return {
        **info,
        **jax.tree.map(lambda a, b: jnp.where(first, a, b), info[key], {k: info[k] for k in info[key]}),
    }
