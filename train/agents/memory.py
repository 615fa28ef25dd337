"""The memory a training config needs against the machine's: sizes that cannot fit are refused before
anything compiles (`twowheel train` checks after load_config, before the run dir is made).

    check(cfg, "configs/balance.yaml", ["train.num_envs=1000000000"])   # ConfigError: one line

The estimate is a floor, from three parts (the compiled step needs more besides: its temporaries):
- env state: each env's MuJoCo data (MjData's buffer of the config's model; float32 on MJX, the
  float64 original and a private MjModel per env on C MuJoCo) and its observations, for num_envs
  envs (and brax's num_eval_envs while it evaluates);
- the rollout buffer [T, B]: unroll_length x batch_size * num_minibatches transitions for brax
  (observation and next observation, action, raw action, log-prob, reward, discount, truncation),
  n_steps x n_envs for SB3 (observation, action, reward, return, value, log-prob, advantage, start);
- parameters and Adam state: the policy and value nets four times over (parameters, gradients and
  Adam's two moments).
The machine's memory: brax on a GPU, its devices' memory (jax's memory_stats bytes_limit; no check
where a backend does not say); otherwise host RAM (physical, or the cgroup's limit if lower).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NamedTuple

import mujoco

from ...envs import task, terrain, transition
from ..config import Config, ConfigError, registry
from .stack import frame_size

F32 = 4  # bytes
ADAM_COPIES = 4  # parameters, gradients, first and second moments


def check(cfg: Config, source: str | Path, overrides: Sequence[str] = ()) -> None:
    """ConfigError (one line, naming the key of the largest part and where it was set, with the
    estimate) if `cfg` cannot fit in the memory of the machine it would train on."""
    machine = available(cfg)
    if machine is None:
        return
    have, what = machine
    parts = needs(cfg)
    total = sum(size for size, _, _ in parts.values())
    if total <= have:
        return
    key = max(parts.values())[1]
    where = next((f"override {o}" for o in reversed(overrides) if o.partition("=")[0].strip() == key), None)
    shown = ", ".join(f"{name} {_bytes(size)} ({how})" for name, (size, _, how) in parts.items())
    raise ConfigError(
        f"{where or f'{source}: {key}'}: the run needs at least {_bytes(total)} of memory and this "
        f"machine has {_bytes(have)} {what}: {shown}"
    )


class Sizes(NamedTuple):
    """An algorithm's sizes behind the three parts, each with the key that sizes it most."""

    envs: int  # envs held at once
    per_env: int  # bytes of each one's state
    env_key: str
    steps: int  # the rollout buffer's [T, B]
    batch: int
    per_step: int  # bytes of each transition
    buffer_key: str
    params: int  # parameters of the policy and value nets
    params_key: str


def needs(cfg: Config) -> dict[str, tuple[int, str, str]]:
    """part -> (bytes, the key that sizes it most, how it was counted), for the three parts above."""
    hp, model = cfg.train, terrain.model_for(cfg.env)
    data = mujoco.MjData(model).nbuffer  # the arrays MjData holds (its arena is scratch, not counted)
    s = registry.resolve(registry.algo(cfg.algo).memory)(hp, frame_size(hp), model, data)
    return {
        "env state": (s.envs * s.per_env, s.env_key, f"{s.envs:,d} envs x {_bytes(s.per_env)}"),
        "rollout buffer": (
            s.steps * s.batch * s.per_step,
            s.buffer_key,
            f"[{s.steps:,d}, {s.batch:,d}] steps x {s.per_step:,d} B",
        ),
        "parameters and Adam state": (
            ADAM_COPIES * F32 * s.params,
            s.params_key,
            f"{s.params:,d} parameters x {ADAM_COPIES}",
        ),
    }


def brax_sizes(hp: Any, frame: int, model: mujoco.MjModel, data: int) -> Sizes:
    """brax_ppo's: MJX's float32 MjData per env (eval envs too), [unroll_length, batch_size *
    num_minibatches] transitions, the policy and value nets (a privileged critic's wider input)."""
    obs = hp.obs_history * frame
    value_in = transition.PRIVILEGED_SIZE if hp.privileged_critic else obs
    envs = hp.num_envs + (hp.num_eval_envs if hp.run_evals else 0)
    per_env = data // 2 + F32 * (obs + (value_in if hp.privileged_critic else 0))
    per_step = F32 * (2 * (obs + (value_in if hp.privileged_critic else 0)) + 2 * len(task.ACTIONS) + 4)
    policy, value = _mlp(obs, hp.policy_hidden, 2 * len(task.ACTIONS)), _mlp(value_in, hp.value_hidden, 1)
    big = "train.policy_hidden" if policy >= value else "train.value_hidden"
    steps, batch = hp.unroll_length, hp.batch_size * hp.num_minibatches
    return Sizes(
        envs, per_env, "train.num_envs", steps, batch, per_step, "train.batch_size", policy + value, big
    )


def sb3_sizes(hp: Any, frame: int, model: mujoco.MjModel, data: int) -> Sizes:
    """sb3_ppo's: C MuJoCo's float64 MjData and a private MjModel per env, [n_steps, n_envs]
    transitions, the policy and value nets of net_arch."""
    per_step = F32 * (frame + len(task.ACTIONS) + 6)
    params = _mlp(frame, hp.net_arch, len(task.ACTIONS)) + _mlp(frame, hp.net_arch, 1)
    per_env = model.nbuffer + data
    return Sizes(
        hp.n_envs,
        per_env,
        "train.n_envs",
        hp.n_steps,
        hp.n_envs,
        per_step,
        "train.n_steps",
        params,
        "train.net_arch",
    )


def available(cfg: Config) -> tuple[int, str] | None:
    """(bytes, what they are) of the memory `cfg` would train in; None where it is not known."""
    if registry.algo(cfg.algo).sim == "mjx":  # MJX trains on jax's devices
        import jax  # lazy: an MJX run loads it next anyway; only it knows where the run will go

        devices = jax.local_devices()
        if devices[0].platform != "cpu":
            stats = [getattr(d, "memory_stats", lambda: None)() or {} for d in devices]
            limits = [s.get("bytes_limit") for s in stats]
            if not all(isinstance(b, int) and b > 0 for b in limits):
                return None
            return sum(limits), f"on {len(devices)} {devices[0].device_kind}"
    return host_ram(), "of RAM"


def host_ram() -> int:
    """Physical memory in bytes, or the cgroup's limit (a container's) where that is lower."""
    ram = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    for limit in ("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory/memory.limit_in_bytes"):
        try:
            text = Path(limit).read_text().strip()
        except OSError:
            continue
        if text.isdigit():
            ram = min(ram, int(text))
    return ram


def _mlp(inputs: int, hidden: Sequence[int], outputs: int) -> int:
    """Parameters (weights and biases) of a dense net of these widths."""
    sizes = [inputs, *hidden, outputs]
    return sum(a * b + b for a, b in zip(sizes, sizes[1:]))


def _bytes(n: float) -> str:
    """1234567 -> '1.2 MB' (powers of 1000)."""
    for unit in ("B", "KB", "MB", "GB", "TB", "PB"):
        if n < 1000 or unit == "PB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1000
    raise AssertionError("unreachable")
