"""The MJX env: agreement with C MuJoCo, determinism, no NaN, and the LQR through the policy interface."""

import gymnasium
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from twowheel import envs
from twowheel.envs import sensors, sim_parity, task, transition
from twowheel.train.laws.lqr import LQRPolicy

CLEAN = {  # no randomization, pushes, latency or noise: the two sims must then agree
    "randomize": False,
    "push_interval_s": 0.0,
    "latency_substeps_max": 0,
    "obs_noise": {k: 0.0 for k in envs.default_config("balance").obs_noise},
}


@pytest.fixture(scope="module")
def lqr():
    return LQRPolicy.build(envs.robot.load_model(), envs.default_config("balance").ctrl_dt)


@pytest.fixture(scope="module")
def clean_env():
    env = envs.make("balance", **CLEAN)
    return env, jax.jit(env.reset), jax.jit(env.step)


def _synced(clean_env, gym_env, obs_c):
    """An MJX state equal to the Gymnasium env's (same qpos, qvel, command, references)."""
    _, reset, _ = clean_env
    state = reset(jax.random.PRNGKey(0))
    info = dict(state.info)
    info.update(
        {k: jnp.asarray(getattr(gym_env._batch, k)[0], jnp.float32) for k in transition.Carry._fields}
    )
    data = state.pipeline_state.replace(
        qpos=jnp.asarray(gym_env.data.qpos, jnp.float32), qvel=jnp.asarray(gym_env.data.qvel, jnp.float32)
    )
    return state.replace(pipeline_state=data, obs=jnp.asarray(obs_c), info=info)


def test_mjx_agrees_with_c_mujoco_under_the_same_controller(clean_env, lqr):
    """Same start, LQR closing the loop in each sim: 2 s of trajectory, rewards and dones.

    Bars at ~10x the gaps measured at this seed on the CPU (2026-12-24): position 6.4 um and the
    reward's travel error 4.6 um, pitch 0.00052 deg, reward 3.1e-4 a step (|reward| ~2.4), no done
    differs. Other seeds give up to 1.7 mm and 0.15 deg (the upright's instability amplifies
    float32 rounding along some trajectories).
    """
    _, _, step = clean_env
    gym_env = gymnasium.make("TwoWheel-Balance-v0", **CLEAN).unwrapped
    obs_c, _ = gym_env.reset(seed=3)
    state = _synced(clean_env, gym_env, obs_c)
    worst_pos = worst_pitch = worst_reward = 0.0
    for _ in range(100):
        obs_c, reward_c, terminated, _, _ = gym_env.step(lqr.act(np, obs_c.astype(np.float64)))
        state = step(state, lqr.act(jnp, state.obs))
        assert bool(terminated) == bool(state.done)
        worst_reward = max(worst_reward, abs(reward_c - float(state.reward)))
        q_c, q_j = gym_env.data.qpos, np.asarray(state.pipeline_state.qpos)
        travel_gap = abs(gym_env.travel_error - float(state.info["travel_error"]))
        worst_pos = max(worst_pos, np.abs(q_c[:2] - q_j[:2]).max(), travel_gap)
        worst_pitch = max(
            worst_pitch,
            abs(sensors.pitch_roll_yaw(np, q_c[3:7])[0] - sensors.pitch_roll_yaw(np, q_j[3:7])[0]),
        )
    assert worst_pos < 6e-5 and worst_pitch < np.deg2rad(0.005), (worst_pos, worst_pitch)
    assert worst_reward < 3e-3, worst_reward


def test_mjx_agrees_with_c_mujoco_under_the_same_actions(clean_env):
    """Open loop, same action sequence: turning on the spot while the legs pump, 1.5 s (sim_parity)."""
    _, _, step = clean_env
    gym_env = gymnasium.make("TwoWheel-Balance-v0", **CLEAN).unwrapped
    obs_c, _ = gym_env.reset(seed=2, options={"start": sim_parity.UPRIGHT_START})
    state = _synced(clean_env, gym_env, obs_c)
    lay = gym_env.task_spec.layout
    yaw0, leg0 = gym_env.yaw_ref, gym_env.data.qpos[lay.leg_qpos].copy()
    worst = sim_parity.turn_and_pump(gym_env, step, state)
    q_c = gym_env.data.qpos
    yaw_c = sensors.pitch_roll_yaw(np, q_c[3:7])[2]
    # It really turned and pumped (not a trivial rest): heading and legs moved.
    assert abs(sensors.wrap_angle(np, yaw_c - yaw0)) > 0.2 and np.abs(q_c[lay.leg_qpos] - leg0).max() > 0.02
    # Bars at ~10x the gaps measured on the CPU (2026-12-24): heading 7.1e-7 rad, wheel angle
    # 5.2e-4 rad, legs 8.0e-6 m, height 8.3e-8 m.
    assert worst[0] < 7e-6 and worst[1] < 5e-3 and worst[2] < 1e-4 and worst[3] < 1e-6, worst


@pytest.fixture(scope="module")
def batch_rollout():
    """Jitted: 16 envs with every robustness feature on, 500 steps (a full 10 s episode)."""
    env = envs.make("balance", init_pitch_deg=10.0)
    pol = LQRPolicy.build(env.mj_model, env.cfg.ctrl_dt)

    @jax.jit
    def run(rng, random_actions):
        state = jax.vmap(env.reset)(jax.random.split(rng, 16))

        def one(state, key):
            lqr_action = pol.act(jnp, state.obs)
            noise = jax.random.uniform(key, lqr_action.shape, minval=-1, maxval=1)
            action = jnp.where(random_actions, noise, lqr_action)
            state = jax.vmap(env.step)(state, action)
            return state, (state.done, state.reward, state.obs, state.metrics["nonfinite"])

        return jax.lax.scan(one, state, jax.random.split(rng, 500))[1]

    return run


def test_lqr_keeps_the_vectorized_env_upright_from_10_degrees(batch_rollout):
    done, reward, obs, nonfinite = batch_rollout(jax.random.PRNGKey(0), False)
    assert float(done.sum()) == 0.0  # none of 16 robots fell in 10 s, with pushes, noise, latency
    # Upright, not just not fallen: the mean lean over the last 2 s (pushes, shifted COMs) is small.
    assert float(jnp.abs(obs[-100:, :, 0]).mean()) < np.sin(np.deg2rad(3))


def test_random_actions_give_no_nan_and_the_same_seed_the_same_episode(batch_rollout):
    a = batch_rollout(jax.random.PRNGKey(1), True)
    b = batch_rollout(jax.random.PRNGKey(1), True)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
    done, reward, obs, nonfinite = a
    assert np.isfinite(np.asarray(obs)).all() and np.isfinite(np.asarray(reward)).all()
    assert float(nonfinite.sum()) == 0.0
    assert float(done.sum()) > 0  # random actions do fall over


def test_env_api_sizes():
    env = envs.make("drive")
    assert env.observation_size == task.OBS_SIZE == 21 and env.action_size == 4
