"""brax_loop's training step is brax's: from one seed it trains the very parameters `ppo.train` does."""

from __future__ import annotations

import dataclasses

import jax
import numpy as np
import pytest
from brax.training.agents.ppo import train as ppo
from pendulum import EPISODE, HP, Pendulum

from twowheel.train.agents import brax_ppo
from twowheel.train.agents.brax_loop import Loop

# test_brax_ppo's shapes (so its compiled step serves here too), two epochs of two training steps
# with episodes ending inside them: every key split of brax's loop (epoch, step, unroll, minibatch)
# is taken more than once
SMALL = dataclasses.replace(HP, num_timesteps=256, num_evals=3, run_evals=False)


@pytest.mark.slow
def test_the_loop_trains_what_brax_ppo_train_trains() -> None:
    hp, seed = SMALL, 5
    _, brax_params, _ = ppo.train(
        environment=Pendulum(),
        num_timesteps=hp.num_timesteps,
        num_evals=hp.num_evals,
        episode_length=EPISODE,
        num_envs=hp.num_envs,
        batch_size=hp.batch_size,
        num_minibatches=hp.num_minibatches,
        unroll_length=hp.unroll_length,
        num_updates_per_batch=hp.num_updates_per_batch,
        learning_rate=hp.learning_rate,
        entropy_cost=hp.entropy_cost,
        discounting=hp.discounting,
        gae_lambda=hp.gae_lambda,
        clipping_epsilon=hp.clipping_epsilon,
        reward_scaling=hp.reward_scaling,
        normalize_observations=hp.normalize_observations,
        max_grad_norm=hp.max_grad_norm,
        network_factory=brax_ppo._network_factory(hp),
        run_evals=False,
        seed=seed,
    )
    loop = Loop(
        Pendulum(),
        hp,
        seed=seed,
        episode_length=EPISODE,
        wrap_env_fn=None,
        network_factory=brax_ppo._network_factory(hp),
    )
    state, steps = loop.state, 0
    for _ in range(hp.num_evals - 1):
        state = state._replace(key=loop.epoch_key())
        for _ in range(hp.num_timesteps // ((hp.num_evals - 1) * loop.env_steps_per_step)):
            state, _ = loop.step(state)
            steps += 1
    assert steps == 4
    ours = jax.tree.leaves(loop.params(state))
    theirs = jax.tree.leaves(brax_params)
    assert len(ours) == len(theirs)
    for mine, brax in zip(ours, theirs, strict=True):
        # measured equal to the last bit on the CPU (the same XLA ops in the same order)
        np.testing.assert_allclose(np.asarray(mine), np.asarray(brax), rtol=1e-6, atol=1e-7)
    assert float(jax.device_get(state.totals["episodes"])) > 0  # episodes ended and were counted
