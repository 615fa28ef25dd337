"""PPO's training step from brax's own parts (0.14.2), compiled once and kept by JAX's cache.

Why not `ppo.train` itself: brax reports the training rollouts' episodes through a host callback
inside its compiled epoch (`log_training_metrics`), and JAX never writes a program that holds a
host callback to its persistent cache, so every launch compiled the training step anew (docs/perf.md,
"Repeat launches"). The step here is brax's: `acting.generate_unroll`, `ppo_losses.compute_ppo_loss`,
`gradients.loss_and_pgrad`, `running_statistics` and brax's networks, with brax's key splits, so it
trains what `ppo.train` trains (tests/test_brax_loop.py holds the two to equal parameters). What
differs: the finished episodes' sums leave the step in its state (`LoopState.totals`), read by the
host at any step, and the host loops over training steps, so progress needs no callback and a
stop can be seen between steps. One device: the step is a `jax.jit` program.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import optax
from brax.envs.wrappers import training as brax_wrappers
from brax.training import acting, gradients
from brax.training.acme import running_statistics, specs
from brax.training.agents.ppo import losses as ppo_losses
from brax.training.agents.ppo import networks as ppo_networks

from ..config.registry import BraxPPO

EXTRA_FIELDS = ("truncation", "episode_metrics", "episode_done")  # what brax's unroll keeps


class LoopState(NamedTuple):
    """Everything one training step reads and writes; `totals` sums the finished episodes."""

    optimizer_state: Any
    params: ppo_losses.PPONetworkParams
    normalizer_params: running_statistics.RunningStatisticsState
    env_state: Any  # the wrapped env's batched State, leading dim num_envs
    key: jax.Array
    totals: dict[str, jax.Array]  # 'episodes' finished, and 'episode/<metric>' summed over them


class Loop:
    """The wrapped env, brax's networks and optimizer, and the jitted training step of one config.

    `Loop(env, hp, ...)` resets the envs and initializes the networks as `ppo.train` does for the
    same seed. `state, losses = loop.step(state)` runs one training step: `unrolls_per_step`
    unrolls of `unroll_length`, then `num_updates_per_batch` passes of SGD; `losses` holds its mean
    loss terms. `loop.epoch_key()` gives each epoch's key, as brax draws it.
    """

    def __init__(
        self,
        environment: Any,
        hp: BraxPPO,
        *,
        seed: int,
        episode_length: int,
        wrap_env_fn: Callable[..., Any] | None,
        network_factory: Callable[..., ppo_networks.PPONetworks],
        restore_params: tuple[Any, Any, Any] | None = None,
    ):
        self.hp, self.episode_length = hp, episode_length
        key = jax.random.PRNGKey(seed)
        global_key, local_key = jax.random.split(key)
        local_key = jax.random.fold_in(local_key, jax.process_index())
        self._local_key, key_env, self.eval_key = jax.random.split(local_key, 3)
        key_policy, key_value = jax.random.split(global_key)
        self.wrap_env_fn = wrap_env_fn or brax_wrappers.wrap  # ppo.train's default
        self.env = self.wrap_env_fn(
            environment, episode_length=episode_length, action_repeat=hp.action_repeat, randomization_fn=None
        )
        env_state = jax.jit(self.env.reset)(jax.random.split(key_env, hp.num_envs))
        obs_shape = jax.tree_util.tree_map(lambda x: x.shape[1:], env_state.obs)
        normalize = running_statistics.normalize if hp.normalize_observations else (lambda x, y: x)
        self.network = network_factory(obs_shape, self.env.action_size, preprocess_observations_fn=normalize)
        self.make_policy = ppo_networks.make_inference_fn(self.network)
        adam = optax.adam(learning_rate=hp.learning_rate)
        self._optimizer = optax.chain(optax.clip_by_global_norm(hp.max_grad_norm), adam)
        params = ppo_losses.PPONetworkParams(
            policy=self.network.policy_network.init(key_policy),
            value=self.network.value_network.init(key_value),
        )
        obs_spec = jax.tree_util.tree_map(
            lambda x: specs.Array(x.shape[-1:], jnp.dtype("float32")), env_state.obs
        )
        normalizer = running_statistics.init_state(obs_spec, std_eps=0.0, mode="welford")
        optimizer_state = self._optimizer.init(params)
        if restore_params is not None:
            normalizer = restore_params[0]
            params = params.replace(policy=restore_params[1], value=restore_params[2])
        self._metric_names = tuple(env_state.info["episode_metrics"])
        self.state = LoopState(
            optimizer_state, params, normalizer, env_state, self._local_key, self.zero_totals()
        )
        self.unrolls_per_step = hp.batch_size * hp.num_minibatches // hp.num_envs
        self.env_steps_per_step = hp.batch_size * hp.unroll_length * hp.num_minibatches * hp.action_repeat
        self.step = jax.jit(self._training_step, donate_argnums=0)

    def epoch_key(self) -> jax.Array:
        """The next epoch's key: brax splits one per epoch off its local key, then one per device."""
        epoch_key, self._local_key = jax.random.split(self._local_key)
        return jax.random.split(epoch_key, 1)[0]

    def zero_totals(self) -> dict[str, jax.Array]:
        """Totals at zero, as the step writes them: the count of finished episodes and their sums."""
        names = ("episodes", *(f"episode/{name}" for name in self._metric_names))
        return {name: jnp.zeros((), jnp.float32) for name in names}

    def params(self, state: LoopState) -> tuple[Any, Any, Any]:
        """(normalizer, policy, value): brax's parameter tuple, as `make_policy` takes it."""
        return state.normalizer_params, state.params.policy, state.params.value

    def _loss_and_grad(self) -> Callable[..., Any]:
        hp = self.hp
        loss = functools.partial(
            ppo_losses.compute_ppo_loss,
            ppo_network=self.network,
            entropy_cost=hp.entropy_cost,
            discounting=hp.discounting,
            reward_scaling=hp.reward_scaling,
            gae_lambda=hp.gae_lambda,
            clipping_epsilon=hp.clipping_epsilon,
            normalize_advantage=True,
        )
        return gradients.loss_and_pgrad(loss, pmap_axis_name=None, has_aux=True)

    def _training_step(self, state: LoopState) -> tuple[LoopState, dict[str, jax.Array]]:
        """brax's `training_step`: unrolls, the normalizer's update, SGD; the episodes summed."""
        hp = self.hp
        key_sgd, key_unroll, new_key = jax.random.split(state.key, 3)
        policy = self.make_policy(self.params(state))

        def unroll(carry, _):
            env_state, key = carry
            key, next_key = jax.random.split(key)
            env_state, data = acting.generate_unroll(
                self.env, env_state, policy, key, hp.unroll_length, extra_fields=EXTRA_FIELDS
            )
            return (env_state, next_key), data

        (env_state, _), data = jax.lax.scan(
            unroll,
            (state.env_state, key_unroll),
            (),
            length=self.unrolls_per_step,
        )
        # [unrolls, T, envs] -> [unrolls * envs, T], as brax lays out its batch
        data = jax.tree_util.tree_map(lambda x: jnp.swapaxes(x, 1, 2), data)
        data = jax.tree_util.tree_map(lambda x: jnp.reshape(x, (-1,) + x.shape[2:]), data)
        normalizer = running_statistics.update(state.normalizer_params, data.observation, pmap_axis_name=None)
        (optimizer_state, params, _), losses = jax.lax.scan(
            functools.partial(self._sgd_step, data=data, normalizer_params=normalizer),
            (state.optimizer_state, state.params, key_sgd),
            (),
            length=hp.num_updates_per_batch,
        )
        extras = data.extras["state_extras"]
        done = extras["episode_done"]
        totals = {"episodes": state.totals["episodes"] + jnp.sum(done)}
        for name in self._metric_names:
            key = f"episode/{name}"
            totals[key] = state.totals[key] + jnp.sum(extras["episode_metrics"][name] * done)
        means = jax.tree_util.tree_map(jnp.mean, losses)
        return LoopState(optimizer_state, params, normalizer, env_state, new_key, totals), means

    def _sgd_step(self, carry, _, data, normalizer_params):
        """One pass over the batch in shuffled minibatches (brax's `sgd_step`)."""
        optimizer_state, params, key = carry
        key, key_perm, key_grad = jax.random.split(key, 3)

        def minibatches(x: jax.Array) -> jax.Array:
            x = jax.random.permutation(key_perm, x)
            return jnp.reshape(x, (self.hp.num_minibatches, -1) + x.shape[1:])

        (optimizer_state, params, _), metrics = jax.lax.scan(
            functools.partial(self._minibatch_step, normalizer_params=normalizer_params),
            (optimizer_state, params, key_grad),
            jax.tree_util.tree_map(minibatches, data),
            length=self.hp.num_minibatches,
        )
        return (optimizer_state, params, key), metrics

    def _minibatch_step(self, carry, data, normalizer_params):
        """One gradient step on one minibatch (brax's `minibatch_step`)."""
        optimizer_state, params, key = carry
        key, key_loss = jax.random.split(key)
        (_, metrics), grads = self._loss_and_grad()(params, normalizer_params, data, key_loss)
        updates, optimizer_state = self._optimizer.update(grads, optimizer_state)
        return (optimizer_state, optax.apply_updates(params, updates), key), metrics

    def evaluator(self, environment: Any) -> acting.Evaluator:
        """brax's evaluator of the deterministic policy over `num_eval_envs` episodes (run_evals)."""
        hp = self.hp
        eval_env = self.wrap_env_fn(
            environment,
            episode_length=self.episode_length,
            action_repeat=hp.action_repeat,
            randomization_fn=None,
        )
        return acting.Evaluator(
            eval_env,
            functools.partial(self.make_policy, deterministic=True),
            num_eval_envs=hp.num_eval_envs,
            episode_length=self.episode_length,
            action_repeat=hp.action_repeat,
            key=self.eval_key,
        )
