"""Terrain: slopes (tilted gravity) and bumps, the LQR's leg levelling, and MJX against C MuJoCo there."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from twowheel import envs
from twowheel.envs import randomize, task
from twowheel.envs.gym_env import TwoWheelGymEnv
from twowheel.envs.robot import CONTROL_DT, load_model
from twowheel.train.laws.lqr import LQRPolicy

CLEAN = {
    "randomize": False,
    "push_interval_s": 0.0,
    "latency_substeps_max": 0,
    "obs_noise": {k: 0.0 for k in envs.default_config("drive").obs_noise},
    "command_resample_s": 0.0,
    "slope_deg": 10.0,
    "bumps": 4,
    "bump_height": 0.04,
}
START = np.array([0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.0])  # upright, at rest, heading +x, mid legs


def terrain_u(slope_u: float, downhill_u: float, bump_u: float) -> np.ndarray:
    """Model uniforms: nominal robot; slope share and downhill heading; bumps across +x."""
    u = np.full(randomize.UNIFORMS, 0.5)
    u[randomize.ROBOT_UNIFORMS :] = [slope_u, downhill_u, 0.0, 0.5, bump_u]
    return u


@pytest.fixture(scope="module")
def lqr():
    return LQRPolicy.build(load_model(), CONTROL_DT)


def roll_after(policy, model_u, seconds=4.0, command=(0.0, 0.0, 0.08)):
    env = TwoWheelGymEnv("drive", **CLEAN)
    obs, _ = env.reset(seed=0, options={"start": START, "model": model_u, "command": np.array(command)})
    for _ in range(round(seconds / CONTROL_DT)):
        obs, _, done, _, _ = env.step(policy.act(np, obs.astype(np.float64)))
        assert not done
    return np.rad2deg(task.read(np, env.task_spec, env.data.qpos, env.data.qvel, env.down).roll)


@pytest.mark.parametrize("downhill", [0.25, 0.75])  # to the left, to the right of the heading
def test_lqr_levels_the_body_on_a_side_slope_with_its_legs(lqr, downhill):
    u = terrain_u(1.0, downhill, 0.0)  # 10 deg across the heading
    stiff = dataclasses.replace(lqr, level_gain=0.0)  # the same LQR with its legs held level
    assert abs(roll_after(stiff, u)) > 8.0
    band = np.rad2deg(np.arctan(lqr.level_deadband))  # it levels to the edge of its deadband
    assert abs(roll_after(lqr, u)) < band + 0.5


def test_an_upright_start_on_a_ramp_reads_upright():
    env = TwoWheelGymEnv("drive", **CLEAN)
    env.reset(seed=0, options={"start": START, "model": terrain_u(1.0, 0.5, 0.0), "command": np.zeros(3)})
    s = task.read(np, env.task_spec, env.data.qpos, env.data.qvel, env.down)
    assert abs(s.pitch) < 1e-6 and abs(s.roll) < 1e-6  # against gravity, on a 10 deg ramp (uphill ahead)
    assert np.isclose(np.rad2deg(np.arccos(-env.down[2])), 10.0)


def test_mjx_agrees_with_c_mujoco_over_bumps_on_a_side_slope(lqr):
    """Same start and terrain, LQR driving 0.5 m/s across 2 cm bumps on a 5 deg side slope, 3 s:
    trajectory, observations, rewards and dones."""
    u = terrain_u(0.5, 0.25, 0.5)
    command = np.array([0.5, 0.0, 0.08])
    gym_env = TwoWheelGymEnv("drive", **CLEAN)
    obs_c, _ = gym_env.reset(seed=0, options={"start": START, "model": u, "command": command})
    env = envs.make("drive", **CLEAN)
    state = jax.jit(env.reset_with)(
        jax.random.PRNGKey(0),
        jnp.asarray(START, jnp.float32),
        jnp.asarray(u, jnp.float32),
        jnp.asarray(command),
    )
    step = jax.jit(env.step)
    np.testing.assert_allclose(np.asarray(state.obs), obs_c, atol=1e-5)
    lifted, worst = 0.0, np.zeros(4)
    wheel = gym_env.model.body("wheel_L").id
    for _ in range(150):
        obs_c, reward_c, done, _, _ = gym_env.step(lqr.act(np, obs_c.astype(np.float64)))
        state = step(state, lqr.act(jnp, state.obs))
        assert not done and not bool(state.done)
        q_c, q_j = gym_env.data.qpos, np.asarray(state.pipeline_state.qpos)
        lifted = max(lifted, gym_env.data.xpos[wheel, 2] - 0.08)
        worst = np.maximum(
            worst,
            [
                np.abs(q_c[:2] - q_j[:2]).max(),
                abs(q_c[2] - q_j[2]),
                np.abs(obs_c - state.obs)[:3].max(),
                abs(reward_c - float(state.reward)),
            ],
        )
    assert gym_env.data.qpos[0] > 1.0 and lifted > 0.01  # it drove over at least one bump
    # Bars at ~10x the gaps measured on the CPU (2026-12-24): position 4.2e-5 m, height 2.1e-5 m,
    # gravity direction 4.9e-5, reward 1.1e-3 a step.
    assert worst[0] < 4e-4 and worst[1] < 2e-4 and worst[2] < 5e-4 and worst[3] < 0.01, worst
