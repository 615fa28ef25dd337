"""C MuJoCo envs against the raw `mj_step` calls they make (gym_step_overhead_ratio).

    python scripts/bench_gym.py [STEPS]

Steps balance envs under the LQR (so the robots stand and contacts are the usual ones): the SB3
VecEnv (train/agents/vec_env.py) at SB3PPO's default n_envs, auto-resets and per-env infos included, and
the bare batch (envs/cpu_batch.py) at N = 1, 16, 64, 256 (its step alone; N = 1 is TwoWheelGymEnv's
core). Each env's state (MuJoCo's integration state, warm start included) is saved before each step;
after the run the same models replay, step by step and env by env, one `mj_step(m, d, substeps)`
from every saved state: the steps' physics in the fewest calls it can take, on a second MjData per
env. Per-env-step cost = wall of a batched step / N.
Prints `| metric | value | unit |` rows for BENCHMARKS.md.
"""

from __future__ import annotations

import sys
import time

import mujoco
import numpy as np

from twowheel import envs
from twowheel.envs.cpu_batch import CpuBatch
from twowheel.envs.robot import CONTROL_DT, load_model
from twowheel.train.agents.vec_env import BatchVecEnv
from twowheel.train.config import SB3PPO
from twowheel.train.laws.lqr import LQRPolicy

_STATE = mujoco.mjtState.mjSTATE_INTEGRATION


def _run(batch: CpuBatch, step, obs: np.ndarray, steps: int, lqr: LQRPolicy) -> tuple[float, float]:
    """(seconds in `step`, seconds of its physics replayed) over `steps` batched steps."""
    m0 = batch.models[0]
    saved = np.empty((steps, batch.n, mujoco.mj_stateSize(m0, _STATE)))
    ctrls = np.empty((steps, batch.n, m0.nu))
    env_s = 0.0
    for t in range(steps):
        action = lqr.act(np, obs.astype(np.float64))
        for m, d, row in zip(batch.models, batch.datas, saved[t]):
            mujoco.mj_getState(m, d, row, _STATE)
        t0 = time.perf_counter()
        obs = step(action)
        env_s += time.perf_counter() - t0
        ctrls[t] = envs.task.action_to_ctrl(np, batch.spec, action)
    raw_s, replay = 0.0, [mujoco.MjData(m) for m in batch.models]
    for t in range(steps):  # in the step's order: for each step, env after env
        for m, d, state, ctrl in zip(batch.models, replay, saved[t], ctrls[t]):
            mujoco.mj_setState(m, d, state, _STATE)
            d.ctrl[:] = ctrl
            t0 = time.perf_counter()
            mujoco.mj_step(m, d, batch.spec.substeps)
            raw_s += time.perf_counter() - t0
    return env_s, raw_s


def _bare(n: int, steps: int, lqr: LQRPolicy) -> tuple[float, float]:
    batch = CpuBatch(envs.default_config("balance"), n)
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


def _us(seconds: float, env_steps: int) -> str:
    return f"{1e6 * seconds / env_steps:.1f} us"


def main() -> None:
    total = int(sys.argv[1]) if len(sys.argv) > 1 else 20000  # env steps per measurement
    lqr = LQRPolicy.build(load_model(), CONTROL_DT)
    n = SB3PPO().n_envs
    k = max(total // n, 50)
    env_s, raw_s = _vec(n, k, lqr)
    substeps = round(CONTROL_DT / load_model().opt.timestep)
    print(f"| gym_vec_env_steps_per_s | {k * n / env_s:,.0f} | env steps/s, SB3 VecEnv of {n}, 1 thread |")
    print(f"| gym_raw_mj_step_per_s | {k * n * substeps / raw_s:,.0f} | physics steps/s, same states |")
    print(
        f"| gym_step_overhead_ratio | {env_s / raw_s:.2f} | VecEnv step of {n} envs over its mj_step calls "
        f"({_us(env_s, k * n)} vs {_us(raw_s, k * n)} per env step) |"
    )
    for n in (1, 16, 64, 256):
        k = max(total // n, 50)
        env_s, raw_s = _bare(n, k, lqr)
        print(
            f"| gym_batch_overhead_ratio_n{n} | {env_s / raw_s:.2f} | CpuBatch.step over its mj_step calls "
            f"({_us(env_s, k * n)} vs {_us(raw_s, k * n)} per env step) |"
        )


if __name__ == "__main__":
    main()
