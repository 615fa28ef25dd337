"""Brax-PPO training backend: brax's PPO (0.14.2) as a typed config in, numpy parameters out.

The training step is brax's own, run by brax_loop.Loop (whose docstring says why it does not call
`ppo.train`); this module splits the budget into epochs, checkpoints and reports progress.
Resume: checkpoints hold the network parameters and the observation normalizer (brax's
`restore_params` tuple), so a resumed run continues from them with a fresh optimizer state,
fresh environments and a seed derived from (seed, step); every step it reports counts the
restored run's steps too.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import time
from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from brax.training import networks as brax_networks
from brax.training import types as brax_types
from brax.training.acme import running_statistics
from brax.training.agents.ppo import networks as ppo_networks

from ..config.registry import BraxPPO
from . import brax_loop
from .brax_progress import CompileClock, Progress

Params = dict[str, Any]  # numpy pytree: {'normalizer': {...}, 'policy': {...}, 'value': {...}}
ProgressCb = Callable[[dict[str, Any]], None]
CheckpointCb = Callable[[int, Params], None]


@dataclasses.dataclass
class TrainResult:
    """What `train` returns: final params (numpy) and the run's timing."""

    params: Params
    step: int  # env steps, counting those of the restored run
    metrics: dict[str, Any]  # the last progress dict
    compile_s: float  # seconds spent tracing/compiling (all of it, training and eval)
    train_jit_s: float  # of which inside training epochs: the training step's trace and compile
    train_s: float  # seconds inside training epochs, compiles excluded
    wall_s: float
    make_policy: Callable[..., Any]  # brax's own make_policy(brax_params, deterministic=...)


def _network_factory(hp: BraxPPO) -> Callable[..., ppo_networks.PPONetworks]:
    """brax's make_ppo_networks with the configured hidden sizes (swish, tanh-normal).

    With `privileged_critic` the env's observations are a dict (envs.wrappers.PrivilegedObs): the
    policy reads 'state', the value net 'privileged_state'. On a flat observation (inference) the
    policy net reads it whole, so one set of policy params serves both.
    """
    make = functools.partial(
        ppo_networks.make_ppo_networks,
        policy_hidden_layer_sizes=tuple(hp.policy_hidden),
        value_hidden_layer_sizes=tuple(hp.value_hidden),
        value_obs_key="privileged_state" if hp.privileged_critic else "state",
    )
    if not hp.residual_scale:
        return make
    return lambda *args, **kwargs: _zero_output_layer(make(*args, **kwargs), len(hp.policy_hidden))


def _zero_output_layer(nets: ppo_networks.PPONetworks, hidden: int) -> ppo_networks.PPONetworks:
    """The networks with the policy's output layer initialised at zero (residual PPO).

    brax's tanh-normal policy then starts at loc = 0: its deterministic action tanh(0) = 0, so the
    untrained residual policy is `lqr`; its spread starts at softplus(0), as any brax policy's
    does near init. brax gives every layer one kernel init, hence the wrapped `init`.
    """
    init, name = nets.policy_network.init, f"hidden_{hidden}"

    def zero_init(key: jax.Array) -> Any:
        params = init(key)
        layers = params["params"]
        return {**params, "params": {**layers, name: jax.tree.map(jnp.zeros_like, layers[name])}}

    policy = brax_networks.FeedForwardNetwork(init=zero_init, apply=nets.policy_network.apply)
    return dataclasses.replace(nets, policy_network=policy)


def _networks(obs_size: int, act_size: int, hp: BraxPPO) -> ppo_networks.PPONetworks:
    """The networks `train` builds, rebuilt without the env (brax's checkpoint.load_policy is broken)."""
    normalize = running_statistics.normalize if hp.normalize_observations else (lambda x, _: x)
    return _network_factory(hp)(obs_size, act_size, preprocess_observations_fn=normalize)


def params_to_numpy(params: tuple[Any, Any, Any]) -> Params:
    """brax's (normalizer, policy, value) params -> plain dicts of numpy arrays.

    'normalizer' is always the policy's (flat) one; a privileged critic's dict normalizer keeps its
    'privileged_state' half as 'value_normalizer', so readers of the policy need not know of it.
    """
    norm, policy, value = params

    def half(key: str | None) -> dict[str, np.ndarray]:
        pick = (lambda x: x) if key is None else (lambda x: x[key])
        return {  # copies: a device array's numpy view is read-only, and torch warns on those
            "mean": np.array(pick(norm.mean)),
            "std": np.array(pick(norm.std)),
            "summed_variance": np.array(pick(norm.summed_variance)),
            "count": np.asarray(int(norm.count), dtype=np.uint64),
            "std_eps": np.asarray(norm.std_eps, dtype=np.float32),
        }

    split = isinstance(norm.mean, dict)
    out = {"normalizer": half("state" if split else None)}
    if split:
        out["value_normalizer"] = half("privileged_state")
    return {**out, "policy": jax.tree.map(np.array, policy), "value": jax.tree.map(np.array, value)}


def config_mismatch(params: Params, hp: BraxPPO, frame: int, estimate: int) -> tuple[str, Any, Any] | None:
    """(key, the checkpoint's value, hp's) of the first network key of `hp` the numpy `params` (a
    checkpoint's) do not fit, or None: read off their kernels, before anything is built or compiled.
    `frame`: one observation's width, of which `estimate` is the in-loop estimate (estimate_obs)."""

    def widths(net: str) -> list[tuple[int, int]]:
        layers = params[net]["params"]
        return [tuple(layers[f"hidden_{i}"]["kernel"].shape) for i in range(len(layers))]

    policy, value = widths("policy"), widths("value")
    for key, layers in (("policy_hidden", policy), ("value_hidden", value)):
        if (have := [out for _, out in layers[:-1]]) != list(getattr(hp, key)):
            return f"train.{key}", have, list(getattr(hp, key))
    inputs = policy[0][0]
    if inputs != hp.obs_history * frame:
        other = frame - estimate if hp.estimate_obs else frame + estimate  # the frame of the other choice
        if inputs % frame == 0:
            return "train.obs_history", inputs // frame, hp.obs_history
        if inputs % other == 0:
            return "train.estimate_obs", not hp.estimate_obs, hp.estimate_obs
        return "train.obs_history", inputs / frame, hp.obs_history
    if ("value_normalizer" in params) != hp.privileged_critic:
        return "train.privileged_critic", not hp.privileged_critic, hp.privileged_critic
    return None


def params_to_brax(params: Params | tuple[Any, Any, Any]) -> tuple[Any, Any, Any]:
    """Plain numpy params (from `params_to_numpy` or a checkpoint) -> brax's params tuple."""
    if not isinstance(params, dict):
        return tuple(params)  # already brax's
    n = params["normalizer"]
    halves = (
        {"state": n, "privileged_state": params["value_normalizer"]} if "value_normalizer" in params else None
    )

    def field(name: str):
        if halves is None:
            return jnp.asarray(n[name], jnp.float32)
        return {key: jnp.asarray(h[name], jnp.float32) for key, h in halves.items()}

    count = int(n["count"])
    norm = running_statistics.RunningStatisticsState(
        mean=field("mean"),
        std=field("std"),
        summed_variance=field("summed_variance"),
        count=brax_types.UInt64(hi=count >> 32, lo=count & 0xFFFFFFFF),
        std_eps=float(n["std_eps"]),
    )
    as_jax = functools.partial(jax.tree.map, jnp.asarray)
    return norm, as_jax(dict(params["policy"])), as_jax(dict(params["value"]))


def train(
    env: Any,
    hp: BraxPPO,
    *,
    seed: int,
    episode_length: int,
    checkpoint_cb: CheckpointCb | None,
    progress_cb: ProgressCb | None,
    restore: dict[str, Any] | None = None,
    wrap_env_fn: Callable[..., Any] | None = None,
) -> TrainResult:
    """Train PPO on `env`; call checkpoint_cb(step, numpy params) then progress_cb(dict) per epoch.

    The run is `num_evals - 1` epochs of whole training steps (brax_loop.Loop), as `ppo.train`
    splits it. Progress dicts hold `step`, `wall_s`, `compile_s`, `train_jit_s` (the part of
    compile_s inside training epochs), `train_s`, `steps_per_s` (training time, compiles
    excluded), `eta_s`, the epoch's mean losses (`training/<term>`) and `eval/episode_reward`,
    `eval/episode_length` and `eval/episode_reward/<term>` for each `reward/<term>` in
    state.metrics: with `hp.run_evals` brax's evaluator's (deterministic policy, one episode of
    each of `num_eval_envs` envs, a report at step 0 too), else the means over the episodes the
    training rollouts finished in the epoch (stochastic policy, as SB3 reports), which cost no
    program of their own. Between reports a heartbeat dict (`heartbeat: True`) comes every
    HEARTBEAT_S. `restore={'step': int, 'params': params}` resumes: see the module docstring.
    """
    step0 = int(restore["step"]) if restore else 0
    total, num_evals = int(hp.num_timesteps), int(hp.num_evals)
    per_step = hp.batch_size * hp.unroll_length * hp.num_minibatches * hp.action_repeat
    # brax's split: num_evals - 1 epochs of whole training steps, the budget rounded up
    epochs = max(num_evals - 1, 1)
    steps_per_epoch = math.ceil(total / (epochs * per_step))
    if restore:
        # the original run's epoch length (the same compiled step either way) for the epochs left
        epochs = math.ceil(max(total - step0, 0) / (steps_per_epoch * per_step))
        seed = (seed * 1_000_003 + step0) % 2**31  # fresh rollouts, not a replay of the first run
    planned = step0 + epochs * steps_per_epoch * per_step  # the steps it will really run

    t0 = time.time()
    CompileClock.start()
    try:
        loop = brax_loop.Loop(
            env,
            hp,
            seed=seed,
            episode_length=episode_length,
            wrap_env_fn=wrap_env_fn,
            network_factory=_network_factory(hp),
            restore_params=params_to_brax(restore["params"]) if restore else None,
        )
        progress = Progress(t0, step0, planned, progress_cb)
        evaluator = loop.evaluator(env) if hp.run_evals and epochs else None
        state = loop.state
        if evaluator is not None:
            progress.report(0, evaluator.run_evaluation(loop.params(state), {}), epoch_s=0.0)
        for _ in range(epochs):
            state = state._replace(key=loop.epoch_key(), totals=loop.zero_totals())
            start, losses = time.time(), []
            for i in range(steps_per_epoch):
                state, step_losses = loop.step(state)
                losses.append(step_losses)
                if progress.beat_due():  # reads the totals: waits for this step to finish
                    progress.heartbeat((i + 1) * per_step, jax.device_get(state.totals))
            totals, losses = jax.device_get((state.totals, losses))  # the epoch's end
            progress.epoch_done((steps_per_epoch * per_step), time.time() - start)
            params = loop.params(state)
            if checkpoint_cb is not None:
                checkpoint_cb(progress.step, params_to_numpy(params))
            metrics = {f"training/{k}": np.mean([s[k] for s in losses]) for k in losses[0]}
            if evaluator is not None:
                metrics = evaluator.run_evaluation(params, metrics)
            else:
                metrics.update(progress.episode_means(totals))
            progress.report(progress.step - step0, metrics)
        wall = time.time() - t0
        last = progress.last
        return TrainResult(
            params=params_to_numpy(loop.params(state)),
            step=progress.step,
            metrics=last,
            compile_s=CompileClock.seconds(t0, time.time()),
            train_jit_s=progress.train_jit_s,
            train_s=last.get("train_s", 0.0),
            wall_s=wall,
            make_policy=loop.make_policy,
        )
    finally:
        CompileClock.stop()


def make_inference_fn(
    obs_size: int, act_size: int, hp: BraxPPO, params: Params | tuple[Any, Any, Any]
) -> Callable[[jax.Array], jax.Array]:
    """Jitted deterministic policy obs[B, obs] -> tanh(loc)[B, act], no env needed.

    It reads the policy's observation alone: numpy params drop a privileged critic's normalizer.
    """
    nets = _networks(obs_size, act_size, hp)
    if isinstance(params, dict):
        params = {k: v for k, v in params.items() if k != "value_normalizer"}
    norm, policy, _ = params_to_brax(params)

    @jax.jit
    def act(obs: jax.Array) -> jax.Array:
        logits = nets.policy_network.apply(norm, policy, obs)
        return nets.parametric_action_distribution.mode(logits)

    return act
