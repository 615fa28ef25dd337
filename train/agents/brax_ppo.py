"""Brax-PPO training backend: a thin, typed layer over `brax.training.agents.ppo.train` (0.14.2).

Resume: brax 0.14.2 restores only network parameters (`restore_params`, or
`restore_checkpoint_path` which loads the same (normalizer, policy, value) tuple); it
re-initialises the Adam state and always counts env steps from 0. So a resumed run continues from
the saved params and observation normalizer with a fresh optimizer state, fresh environments and
a seed derived from (seed, step); this module adds the saved step to every step it reports.
Checkpoints go through `policy_params_fn` (brax's own `save_checkpoint_path` is not used).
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
from brax.training.agents.ppo import train as ppo

from ..config.registry import BraxPPO
from . import jax_compat
from .brax_progress import CompileClock, TrainingEpisodes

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


def _check(hp: BraxPPO, devices: int) -> None:
    """Raise ValueError for batch shapes brax would reject with a bare assert (or mis-reshape)."""
    n, b, m = hp.num_envs, hp.batch_size, hp.num_minibatches
    if n % devices:
        raise ValueError(f"num_envs={n} must divide by the device count {devices}")
    if (b * m) % n:
        raise ValueError(f"batch_size*num_minibatches={b * m} must divide by num_envs={n}")
    if b % devices:  # each device reshapes its share of the batch into num_minibatches
        raise ValueError(f"batch_size={b} must divide by the device count {devices}")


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
        return {
            "mean": np.asarray(pick(norm.mean)),
            "std": np.asarray(pick(norm.std)),
            "summed_variance": np.asarray(pick(norm.summed_variance)),
            "count": np.asarray(int(norm.count), dtype=np.uint64),
            "std_eps": np.asarray(norm.std_eps, dtype=np.float32),
        }

    split = isinstance(norm.mean, dict)
    out = {"normalizer": half("state" if split else None)}
    if split:
        out["value_normalizer"] = half("privileged_state")
    return {**out, "policy": jax.tree.map(np.asarray, policy), "value": jax.tree.map(np.asarray, value)}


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


def _floats(metrics: dict[str, Any]) -> dict[str, float]:
    """brax metrics (0-d arrays) -> Python floats."""
    return {k: float(np.asarray(v)) for k, v in metrics.items() if np.ndim(v) == 0}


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
    """Train PPO on `env`; call checkpoint_cb(step, numpy params) then progress_cb(dict) per eval.

    Progress dicts hold `step`, `wall_s`, `compile_s`, `train_jit_s` (the part of compile_s inside
    training epochs), `train_s`, `steps_per_s` (training time, compiles excluded), `eta_s` and every
    brax metric as a float (`eval/episode_reward`, `eval/episode_reward/<term>` for each
    `reward/<term>` in state.metrics, `training/...`). With `hp.run_evals` off brax's evaluator
    never runs, which saves compiling its episode-long unroll (about a third of a launch's JIT,
    measured), and the `eval/episode_*` figures are brax's own means over the last 100 episodes
    the training rollouts finished (stochastic policy, as SB3 reports), with no report at step 0.
    `restore={'step': int, 'params': params}` resumes: see the module docstring for what carries.
    """
    devices = jax.local_device_count() * jax.process_count()
    _check(hp, devices)
    step0 = int(restore["step"]) if restore else 0
    total = int(hp.num_timesteps)
    num_timesteps, num_evals = total, int(hp.num_evals)
    per_step = hp.batch_size * hp.unroll_length * hp.num_minibatches * hp.action_repeat
    if restore:
        # Keep the original run's epoch length (same compiled scan, so the persistent compile
        # cache hits) and run only the epochs still missing.
        per_epoch = math.ceil(total / (max(num_evals - 1, 1) * per_step)) * per_step
        epochs = math.ceil(max(total - step0, 0) / per_epoch)
        num_timesteps, num_evals = epochs * per_epoch, epochs + 1
        seed = (seed * 1_000_003 + step0) % 2**31  # fresh rollouts, not a replay of the first run

    t0 = time.time()
    clock: dict[str, Any] = {"epoch_end": t0, "walltime": 0.0, "train_s": 0.0, "train_jit_s": 0.0, "last": {}}
    box: dict[str, Any] = {"step": step0}
    run_evals = bool(hp.run_evals)
    # brax rounds the budget up to whole epochs: the progress shows the steps it will really run
    epochs_left = max(num_evals - 1, 1)
    planned = step0 + epochs_left * math.ceil(num_timesteps / (epochs_left * per_step)) * per_step

    def heartbeat(steps: int) -> None:
        now = time.time()
        compile_s = CompileClock.seconds(t0, now)
        train_s = max(now - t0 - compile_s, 1e-9)
        if progress_cb is not None:
            progress_cb(
                {
                    "heartbeat": True,
                    "step": step0 + steps,
                    "total_steps": planned,
                    "steps_per_s": steps / train_s,
                    "eta_s": max(planned - step0 - steps, 0) * train_s / steps,
                    "compile_s": compile_s,
                    "eval/episode_reward": episodes.mean_reward(),  # only TrainingEpisodes calls this
                }
            )

    episodes = None if run_evals else TrainingEpisodes(heartbeat)

    def report(step: int, metrics: dict[str, Any]) -> None:
        now = time.time()
        m = _floats(metrics)
        if episodes is not None:
            m.update(episodes.take())
        if "training/walltime" in m:
            # brax times each epoch (compile included); its window ends just before on_params ran
            dt = m["training/walltime"] - clock["walltime"]
            clock["walltime"] = m["training/walltime"]
            end = clock["epoch_end"]
            jit = CompileClock.seconds(end - dt, end)
            clock["train_s"] += max(dt - jit, 0.0)
            clock["train_jit_s"] += jit
        train_s, compile_s = clock["train_s"], CompileClock.seconds(t0, now)
        left = max(planned - step0 - step, 0)
        out = {
            "step": step0 + step,
            "total_steps": planned,
            "wall_s": now - t0,
            "compile_s": compile_s,
            "train_jit_s": clock["train_jit_s"],
            "train_s": train_s,
            "steps_per_s": step / train_s if step and train_s > 0 else 0.0,
            "eta_s": left * (now - t0 - compile_s) / step if step else None,  # evals included
            **m,
        }
        clock["last"] = out
        if progress_cb is not None:
            progress_cb(out)

    def progress(step: int, metrics: dict[str, Any]) -> None:
        if episodes is not None and TrainingEpisodes.KEY in metrics:  # brax's episode logger
            episodes.update(step, metrics)
        else:  # an epoch's end (or, with evals on, an eval)
            report(step, metrics)

    def on_params(step: int, make_policy: Callable[..., Any], params: Any) -> None:
        clock["epoch_end"] = time.time()
        box["make_policy"], box["step"] = make_policy, step0 + step
        if step > 0 and checkpoint_cb is not None:  # step 0: the initial (or restored) params
            checkpoint_cb(step0 + step, params_to_numpy(params))

    CompileClock.start()
    try:
        if num_timesteps == 0:
            params = params_to_brax(restore["params"])  # nothing left to train
        else:
            # each sets only what this jax needs, for this call alone: docs/brax.md
            with jax_compat.patched(), jax_compat.matching_pmap():
                box["make_policy"], params, _ = ppo.train(
                    environment=env,
                    num_timesteps=num_timesteps,
                    num_evals=num_evals,
                    episode_length=episode_length,
                    action_repeat=hp.action_repeat,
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
                    network_factory=_network_factory(hp),
                    num_eval_envs=hp.num_eval_envs,
                    deterministic_eval=True,  # judge the policy that gets exported
                    run_evals=run_evals,
                    log_training_metrics=not run_evals,
                    seed=seed,
                    progress_fn=progress,
                    policy_params_fn=on_params,
                    restore_params=params_to_brax(restore["params"]) if restore else None,
                    wrap_env_fn=wrap_env_fn,
                )
        wall = time.time() - t0
        last = clock["last"]
        return TrainResult(
            params=params_to_numpy(params),
            step=box["step"],
            metrics=last,
            compile_s=CompileClock.seconds(t0, time.time()),
            train_jit_s=clock["train_jit_s"],
            train_s=last.get("train_s", 0.0),
            wall_s=wall,
            make_policy=box.get("make_policy")
            or ppo_networks.make_inference_fn(_networks(env.observation_size, env.action_size, hp)),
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
