"""Training wrappers: a finished episode is redrawn, and its sums stay readable for one step."""

import jax
import jax.numpy as jnp
import numpy as np
from conftest import TRAINING_EPISODE

from twowheel import envs
from twowheel.envs import task, transition
from twowheel.envs.wrappers import ObsHistory

EPISODE = TRAINING_EPISODE  # steps: the `training` fixture (conftest.py) ends an episode in each test


def test_finished_episode_sums_survive_the_redraw_for_one_step(training):
    env, reset, step = training
    state = reset(jax.random.split(jax.random.PRNGKey(0), 2))
    rewards = []
    for _ in range(EPISODE):
        state = step(state, jnp.zeros((2, env.action_size)))
        rewards.append(np.asarray(state.reward))
    assert state.done.tolist() == [1.0, 1.0] and state.info["truncation"].tolist() == [1.0, 1.0]
    ep = state.info["episode_metrics"]
    assert state.info["episode_done"].tolist() == [1.0, 1.0] and ep["length"].tolist() == [EPISODE] * 2
    np.testing.assert_allclose(ep["sum_reward"], np.sum(rewards, axis=0), rtol=1e-5)
    np.testing.assert_allclose(ep["reward/alive"], [EPISODE] * 2)
    state = step(state, jnp.zeros((2, env.action_size)))
    assert state.info["episode_metrics"]["length"].tolist() == [1.0, 1.0]  # cleared, counting again
    assert state.info["episode_done"].tolist() == [0.0, 0.0]


def test_privileged_obs_is_the_noiseless_obs_plus_what_the_sensors_miss(training):
    env, reset, step = training
    state = reset(jax.random.split(jax.random.PRNGKey(1), 2))
    for _ in range(EPISODE):  # the last step ends the episodes: redrawn
        state = step(state, jnp.zeros((2, env.action_size)))
    obs, extra = state.obs["state"].reshape(2, 3, task.OBS_SIZE)[:, -1], state.obs["privileged_state"]
    assert extra.shape == (2, transition.PRIVILEGED_SIZE)
    np.testing.assert_allclose(extra[:, : task.OBS_SIZE], obs, atol=1e-6)
    model_u = extra[:, task.OBS_SIZE + 4 : -4]
    np.testing.assert_array_equal(model_u, state.info["model_u"])  # the redrawn episode's own draw


def test_obs_history_stacks_the_frames_oldest_first_and_restarts_with_the_episode(training):
    """Under the privileged critic and the redraw: the policy's frames shift by one a step, the last
    is this step's observation, a reset fills them all with the first; the critic's obs is unstacked."""
    env, reset, step = training
    assert env.observation_size == {
        "state": (3 * task.OBS_SIZE,),
        "privileged_state": (transition.PRIVILEGED_SIZE,),
    }
    state = reset(jax.random.split(jax.random.PRNGKey(0), 2))
    frames = []  # the noiseless observation of each step, as the privileged obs holds it
    for t in range(EPISODE + 1):
        if t:
            state = step(state, jnp.full((2, env.action_size), 0.3, jnp.float32))
        obs = np.asarray(state.obs["state"]).reshape(2, 3, task.OBS_SIZE)
        frames.append(np.asarray(state.obs["privileged_state"][:, : task.OBS_SIZE]))
        np.testing.assert_array_equal(obs, np.asarray(state.info["obs_history"]))
        start = 0 if t < EPISODE else EPISODE  # the last step ends the episodes: redrawn
        want = [frames[max(i, start)] for i in range(t - 2, t + 1)]
        np.testing.assert_allclose(obs, np.stack(want, 1), atol=1e-6)
    assert not np.allclose(frames[EPISODE - 1], frames[EPISODE])  # the redrawn episode is another start


def test_brax_default_wrapping_restarts_every_carried_field_with_the_episode():
    """ppo.train's default `wrap` (brax's AutoResetWrapper) puts back only the physics and the obs;
    the step after its reset must still be the episode's first step, history included."""
    from brax.envs.wrappers import training as brax_training

    quiet = {k: 0.0 for k in envs.default_config("drive").obs_noise}
    inner = ObsHistory(envs.make("drive", obs_noise=quiet, push_interval_s=0.0), 3)
    env = brax_training.wrap(inner, episode_length=5)
    step = jax.jit(env.step)
    first = jax.jit(env.reset)(jax.random.split(jax.random.PRNGKey(3), 2))
    action = jnp.tile(jnp.array([0.6, -0.4, 0.5, -0.5]), (2, 1))
    reference = step(first, action)  # the episode's first step
    state = reference
    for _ in range(4):  # drives on; the 5th step ends the episode (time limit) and resets
        state = step(state, action)
    assert state.done.tolist() == [1.0, 1.0]
    again = step(state, action)  # the next episode's first step
    carried = [*transition.Carry._fields, "push_countdown", "command_countdown", "obs_history"]
    for key in carried:
        np.testing.assert_allclose(again.info[key], reference.info[key], atol=1e-6, err_msg=key)
    np.testing.assert_allclose(again.obs, reference.obs, atol=1e-6)
