"""C MuJoCo envs against the raw `mj_step` calls they make (gym_step_overhead_ratio).

    python scripts/bench_gym.py [STEPS]

Steps balance envs under the LQR (so the robots stand and contacts are the usual ones): the SB3
VecEnv (train/vec_env.py) at SB3PPO's default n_envs, auto-resets and per-env infos included, and
the bare batch (envs/cpu_batch.py) at N = 1, 16, 64, 256 (its step alone; N = 1 is TwoWheelGymEnv's
core). Each env's state (MuJoCo's integration state, warm start included) is saved before each step;
right after the step the same models replay one `mj_step(m, d, substeps)` from every saved state:
the step's physics in the fewest calls it can take. Per-env-step cost = wall of a batched step / N.
Prints `| metric | value | unit |` rows for BENCHMARKS.md.
"""

from __future__ import annotations

import sys
import time

import mujoco
import numpy as np

import envs
from envs.cpu_batch import CpuBatch
from envs.robot import CONTROL_DT, load_model
from train.config import SB3PPO
from train.lqr import LQRPolicy
from train.vec_env import BatchVecEnv

_STATE = mujoco.mjtState.mjSTATE_INTEGRATION


def _run(batch: CpuBatch, step, obs: np.ndarray, steps: int, lqr: LQRPolicy) -> tuple[float, float]:
    """(seconds in `step`, seconds of its physics replayed) over `steps` batched steps.

    Each step's physics is replayed right after it (so both see the same machine load), from the
    saved states on a second MjData per env.
    """
    size = mujoco.mj_stateSize(batch.models[0], _STATE)
    saved = np.empty((batch.n, size))
    replay = [mujoco.MjData(m) for m in batch.models]
    env_s = raw_s = 0.0
    for _ in range(steps):
        action = lqr.act(np, obs.astype(np.float64))
        for m, d, row in zip(batch.models, batch.datas, saved):
            mujoco.mj_getState(m, d, row, _STATE)
        t0 = time.perf_counter()
        obs = step(action)
        env_s += time.perf_counter() - t0
        for m, d, state, ctrl in zip(batch.models, replay, saved, batch.last_ctrl):
            mujoco.mj_setState(m, d, state, _STATE)
            d.ctrl[:] = ctrl  # the step's action
            t0 = time.perf_counter()
            mujoco.mj_step(m, d, batch.spec.substeps)
            raw_s += time.perf_counter() - t0
    return env_s, raw_s


def _bare(n: int, steps: int, lqr: LQRPolicy) -> tuple[float, float]:
    batch = CpuBatch(envs.resolve_config("balance", {}), n)
    batch.rngs = [np.random.default_rng(i) for i in range(n)]

    def step(action: np.ndarray) -> np.ndarray:
        obs, _, done, _ = batch.step(action)
        if done.any():  # a fall (rare under the LQR): new episodes, as the VecEnv does, but untimed
            obs[done] = batch.reset(np.flatnonzero(done))
        return obs

    return _run(batch, step, batch.reset(range(n)), steps, lqr)


def _vec(n: int, steps: int, lqr: LQRPolicy) -> tuple[float, float]:
    venv = BatchVecEnv("balance", {}, n)
    venv.seed(0)
    return _run(venv.batch, lambda a: venv.step(a.astype(np.float32))[0], venv.reset(), steps, lqr)


def main() -> None:
    total = int(sys.argv[1]) if len(sys.argv) > 1 else 20000  # env steps per measurement
    lqr = LQRPolicy.build(load_model(), CONTROL_DT)
    n = SB3PPO().n_envs
    env_s, raw_s = _vec(n, max(total // n, 50), lqr)
    steps = max(total // n, 50) * n
    substeps = envs.task.TaskSpec.build(envs.default_config("balance"), load_model()).substeps
    print(f"| gym_vec_env_steps_per_s | {steps / env_s:,.0f} | env steps/s, SB3 VecEnv of {n}, 1 thread |")
    print(f"| gym_raw_mj_step_per_s | {steps * substeps / raw_s:,.0f} | physics steps/s, same states |")
    print(f"| gym_step_overhead_ratio | {env_s / raw_s:.2f} | VecEnv step over its mj_step calls, {n} envs |")
    for n in (1, 16, 64, 256):
        k = max(total // n, 50)
        env_s, raw_s = _bare(n, k, lqr)
        print(
            f"| gym_batch_overhead_ratio_n{n} | {env_s / raw_s:.2f} | CpuBatch.step over its mj_step calls "
            f"({1e6 * env_s / (k * n):.1f} vs {1e6 * raw_s / (k * n):.1f} us per env step) |"
        )


if __name__ == "__main__":
    main()
