"""Rollouts: a batch of scenario episodes on MJX or C MuJoCo, one controller, traces [T, B]."""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import json
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import mujoco
import numpy as np

from ... import envs
from ...envs import randomize, sensors, task
from ...envs.config import EnvConfig
from ...envs.cpu_batch import CpuBatch
from ...envs.scenario import Episode, Scenario
from ..runs.metrics import HEARTBEAT_S
from .scenarios import SUITE_ENV

Act = Callable[[np.ndarray], np.ndarray]  # obs [B, OBS_SIZE] -> action [B, 4]
Reset = Callable[[int], None]  # batch size -> None: a controller's episodes start


class WarningLog:
    """MuJoCo's warnings (an unstable simulation: NaN controls, huge accelerations), line by line
    in a log file of ours instead of MUJOCO_LOG.TXT in the current directory and on stderr."""

    def __init__(self, path: Path):
        self.path, self.count = Path(path), 0

    def __call__(self, message: str) -> None:
        self.count += 1
        with contextlib.suppress(OSError), open(self.path, "a", encoding="utf-8") as f:
            f.write(f"{time.strftime('%Y-%m-%d %H:%M:%S')} WARNING: {message}\n")


@contextlib.contextmanager
def mujoco_warnings(path: str | Path) -> Iterator[WarningLog]:
    """Send C MuJoCo's warnings to `path` (made on the first one) for the body; the handler before
    comes back after it. The log's `count` says how many there were."""
    log, previous = WarningLog(path), mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(log)
    try:
        yield log
    finally:
        mujoco.set_mju_user_warning(previous)


def heading_kick(xp, qpos, kick):
    """[..., 2] world xy velocity of a kick [..., 2] given as (forward, sideways) of the robot's heading."""
    yaw = sensors.heading(xp, sensors.rotation(xp, qpos[..., 3:7]))
    c, s = xp.cos(yaw), xp.sin(yaw)
    return xp.stack([c * kick[..., 0] - s * kick[..., 1], s * kick[..., 0] + c * kick[..., 1]], axis=-1)


@functools.cache
def _mjx_fns(env_json: str):
    """(env, jit(vmap(reset_with)), jit(vmap(step))) for one env config (as JSON), built once per process.

    Cached so that every controller of an eval, and every checkpoint of a parity benchmark, reuses
    one compiled step (jit caches by function identity: a fresh closure per batch would re-trace).
    """
    import jax  # lazy, as in MJXSim: a C MuJoCo eval runs without jax
    import jax.numpy as jnp

    env = envs.make(EnvConfig(**json.loads(env_json)))

    def one(state, action, command, kick):
        """One env step with the scenario's command and push (heading frame) applied first."""
        info = {**state.info, "command": command}
        qvel = state.pipeline_state.qvel.at[:2].add(heading_kick(jnp, state.pipeline_state.qpos, kick))
        return env.step(
            state.replace(info=info, pipeline_state=state.pipeline_state.replace(qvel=qvel)), action
        )

    return env, jax.jit(jax.vmap(env.reset_with)), jax.jit(jax.vmap(one))


class MJXSim:
    """A batch of episodes on the MJX env; one jitted vmapped step per control step."""

    def __init__(self, env_cfg: EnvConfig, episodes: list[Episode], seed: int):
        import jax  # lazy: a C MuJoCo eval runs without jax
        import jax.numpy as jnp

        self.jnp = jnp
        _, reset, self._step = _mjx_fns(json.dumps(dataclasses.asdict(env_cfg), sort_keys=True))
        keys = jax.random.split(jax.random.PRNGKey(seed), len(episodes))
        self.state = reset(
            keys,
            jnp.asarray(np.stack([e.start for e in episodes]), jnp.float32),
            jnp.asarray(np.stack([e.model_u for e in episodes]), jnp.float32),
            jnp.asarray(np.stack([e.commands[0] for e in episodes]), jnp.float32),
        )

    def obs(self) -> np.ndarray:
        return np.asarray(self.state.obs)

    def step(self, action: np.ndarray, command: np.ndarray, kick: np.ndarray):
        jnp = self.jnp
        self.state = self._step(
            self.state,
            jnp.asarray(action, jnp.float32),
            jnp.asarray(command, jnp.float32),
            jnp.asarray(kick, jnp.float32),
        )
        d = self.state.pipeline_state
        return np.asarray(d.qpos), np.asarray(d.qvel), np.asarray(self.state.done)


class MujocoSim:
    """The same batch on C MuJoCo: one envs.cpu_batch.CpuBatch, episode i seeded with seed + i."""

    def __init__(self, env_cfg: EnvConfig, episodes: list[Episode], seed: int):
        self.batch = CpuBatch(env_cfg, len(episodes))
        self.batch.rngs = [np.random.default_rng(seed + i) for i in range(len(episodes))]
        options = [{"start": e.start, "model": e.model_u, "command": e.commands[0]} for e in episodes]
        self._obs = self.batch.reset(range(len(episodes)), options)
        self._done = np.zeros(len(episodes), bool)
        b = self.batch
        self._frozen = b.qpos.copy(), b.qvel.copy()

    def obs(self) -> np.ndarray:
        return self._obs

    def step(self, action, command, kick):
        b = self.batch
        b.command[:] = command
        for i in np.flatnonzero(np.any(kick != 0, axis=1)):
            b.datas[i].qvel[:2] += heading_kick(np, b.datas[i].qpos, kick[i])
        obs, _, done, _ = b.step(action)
        # A fallen robot stays where it fell: its rows keep the state of the step it fell on.
        live = ~self._done
        self._obs[live] = obs[live]
        for frozen, now in zip(self._frozen, (b.qpos, b.qvel)):
            frozen[live] = now[live]
        self._done |= done
        return *(x.copy() for x in self._frozen), self._done.astype(np.float32)


def run_suite(
    scenarios: list[Scenario],
    controller: Act,
    sim: str,
    seed: int,
    reset: Reset | None = None,
    heartbeat: Callable[[int, int], None] | None = None,
    env: EnvConfig = SUITE_ENV,
) -> dict[str, dict]:
    """Roll every episode of every scenario as ONE batch (one compile); traces [T, B] per scenario.

    `reset(B)` starts the controller's episodes (a controller with state: the LQR's estimator).
    Shorter episodes hold their last command until the longest ends; their traces are cut back.
    `heartbeat(t, T)` is called every HEARTBEAT_S seconds of the rollout (a CPU rollout of the
    balance suite takes a minute or more). `env` is the suite's env config (scenarios.suite_env).
    """
    eps = [e for sc in scenarios for e in sc.episodes]
    if reset is not None:
        reset(len(eps))
    batch = (MJXSim if sim == "mjx" else MujocoSim)(env, eps, seed)
    spec = task.TaskSpec.build(env, envs.robot.load_model())
    steps = max(len(e.commands) for e in eps)
    commands = np.stack(
        [np.concatenate([e.commands, np.repeat(e.commands[-1:], steps - len(e.commands), 0)]) for e in eps],
        axis=1,
    )  # [T, B, 3]
    fallen = np.zeros((steps, len(eps)), bool)
    down = np.stack([randomize.down(np, env, e.model_u) for e in eps])  # [B, 3]
    trace = {k: [] for k in ("pitch", "roll", "speed", "yaw_rate", "xy", "leg", "torque")}
    beat = time.time()
    for t in range(steps):
        if heartbeat is not None and time.time() - beat >= HEARTBEAT_S:
            beat = time.time()
            heartbeat(t, steps)
        kick = np.array([e.push if e.push_step == t else (0.0, 0.0) for e in eps])
        action = np.asarray(controller(batch.obs()), dtype=np.float64)
        qpos, qvel, done = batch.step(action, commands[t], kick)
        fallen[t] = (done > 0) | (fallen[t - 1] if t else False)
        reading = task.read(np, spec, qpos, qvel, down)  # one pass over the quaternions, as the envs
        trace["pitch"].append(np.where(fallen[t], np.nan, reading.pitch))
        trace["roll"].append(np.where(fallen[t], np.nan, reading.roll))
        trace["speed"].append(task.ground_speed(np, spec, reading, qpos, qvel))  # the truth, not the encoders
        trace["yaw_rate"].append(qvel[:, 5])
        trace["xy"].append(qpos[:, :2])  # the base over the floor: drift is the truth, not the encoders
        trace["leg"].append(qpos[:, spec.layout.leg_qpos].mean(axis=1))
        trace["torque"].append(np.clip(action[:, :2], -1, 1) * spec.torque_limit)
    full = {k: np.stack(v) for k, v in trace.items()}
    out, i = {}, 0
    for sc in scenarios:
        n, length = len(sc.episodes), len(sc.episodes[0].commands)
        cut = {k: v[:length, i : i + n] for k, v in full.items()}
        cut.update(
            fallen=fallen[length - 1, i : i + n],
            labels=np.array([e.label for e in sc.episodes]),
            commands=commands[:length, i : i + n],
            torque_limit=spec.torque_limit,
            dt=env.ctrl_dt,
        )
        out[sc.name] = cut
        i += n
    return out
