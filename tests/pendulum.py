"""The tiny MJX pendulum that brax PPO trains on in the tests (test_brax_ppo, test_brax_learning):
one hinge, one motor, no contacts, real MJX physics that compiles in seconds; and its budgets."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import mujoco
from brax.envs.base import Env, State
from mujoco import mjx

from twowheel.train.config import BraxPPO

PENDULUM_XML = """
<mujoco model="pendulum">
  <option timestep="0.02"/>
  <worldbody>
    <body name="pole">
      <joint name="hinge" type="hinge" axis="0 1 0" damping="0.05"/>
      <geom type="capsule" fromto="0 0 0 0 0 0.5" size="0.04" mass="1"/>
    </body>
  </worldbody>
  <actuator><motor joint="hinge" gear="2" ctrlrange="-1 1" ctrllimited="true"/></actuator>
</mujoco>
"""


class Pendulum(Env):
    """Inverted pendulum on brax's Env API over MJX, with `reward/<term>` metrics like the real envs."""

    def __init__(self) -> None:
        self._model = mjx.put_model(mujoco.MjModel.from_xml_string(PENDULUM_XML))

    @property
    def observation_size(self) -> int:
        return 3

    @property
    def action_size(self) -> int:
        return 1

    @property
    def backend(self) -> str:
        return "mjx"

    def _obs(self, d: mjx.Data) -> jax.Array:
        return jnp.concatenate([jnp.cos(d.qpos), jnp.sin(d.qpos), d.qvel])

    def reset(self, rng: jax.Array) -> State:
        d = mjx.make_data(self._model)
        d = d.replace(qpos=jax.random.uniform(rng, (1,), minval=-0.3, maxval=0.3))
        d = mjx.forward(self._model, d)
        zero = jnp.zeros((), jnp.float32)
        metrics = {"reward/upright": zero, "reward/effort": zero}
        return State(d, self._obs(d), zero, zero, metrics, {})

    def step(self, state: State, action: jax.Array) -> State:
        d = mjx.step(self._model, state.pipeline_state.replace(ctrl=action))
        terms = {"reward/upright": jnp.cos(d.qpos[0]), "reward/effort": -0.01 * jnp.sum(action**2)}
        done = (jnp.abs(d.qpos[0]) > 1.0).astype(jnp.float32)
        # keep keys added by wrappers (brax's EvalWrapper puts 'reward' into metrics)
        metrics = {**state.metrics, **terms}
        return state.replace(
            pipeline_state=d, obs=self._obs(d), reward=sum(terms.values()), done=done, metrics=metrics
        )


EPISODE = 20
# 2 training epochs of 8 envs x unroll 4 x (8*2/8) scans = 64 env steps each, evals on 4 envs.
HP = BraxPPO(
    num_timesteps=128,
    num_envs=8,
    batch_size=8,
    num_minibatches=2,
    unroll_length=4,
    num_updates_per_batch=1,
    num_evals=3,
    policy_hidden=(8, 8),
    value_hidden=(8,),
    num_eval_envs=4,
)

LEARNING_EPISODE = 100  # control steps; an upright pole earns ~1 a step
# 40,960 env steps: 64 envs x unroll 10, 4 epochs of 4 minibatches, evals on 16 envs (~7 s on the
# CPU after its compile); 2 training epochs of 20,480 env steps, a checkpoint after each. Measured at
# seeds 0 / 1 / 2 (2026-12-24): the untrained policy's eval reward 19.4 / 27.2 / 32.7, the last
# 99.5 / 99.9 / 99.8; at brax's default 3e-4 learning rate and half the steps it does not learn at
# every seed (23, 41, 27).
LEARNING = dataclasses.replace(
    HP,
    num_timesteps=40_960,
    num_envs=64,
    batch_size=64,
    num_minibatches=4,
    unroll_length=10,
    num_updates_per_batch=4,
    num_evals=3,
    policy_hidden=(32, 32),
    value_hidden=(32, 32),
    num_eval_envs=16,
    learning_rate=3e-3,
)
