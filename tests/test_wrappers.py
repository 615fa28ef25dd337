"""Training wrappers: a finished episode is redrawn, and its sums stay readable for one step."""

import jax
import jax.numpy as jnp
import numpy as np

from twowheel import envs
from twowheel.envs.wrappers import wrap_for_training


def test_finished_episode_sums_survive_the_redraw_for_one_step():
    env = wrap_for_training(envs.make("balance"), episode_length=3)
    step = jax.jit(env.step)
    state = jax.jit(env.reset)(jax.random.split(jax.random.PRNGKey(0), 2))
    rewards = []
    for _ in range(3):
        state = step(state, jnp.zeros((2, env.action_size)))
        rewards.append(np.asarray(state.reward))
    assert state.done.tolist() == [1.0, 1.0] and state.info["truncation"].tolist() == [1.0, 1.0]
    ep = state.info["episode_metrics"]
    assert state.info["episode_done"].tolist() == [1.0, 1.0] and ep["length"].tolist() == [3.0, 3.0]
    np.testing.assert_allclose(ep["sum_reward"], np.sum(rewards, axis=0), rtol=1e-5)
    np.testing.assert_allclose(ep["reward/alive"], [3.0, 3.0])
    state = step(state, jnp.zeros((2, env.action_size)))
    assert state.info["episode_metrics"]["length"].tolist() == [1.0, 1.0]  # cleared, counting again
    assert state.info["episode_done"].tolist() == [0.0, 0.0]
