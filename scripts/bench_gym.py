"""The Gymnasium env on C MuJoCo against the raw `mj_step` calls it makes (gym_step_overhead_ratio).

    python scripts/bench_gym.py [STEPS]

Steps `TwoWheel-Balance-v0` under the LQR (so the robot stands and contacts are the usual ones),
timing `env.step` alone; then replays the same number of `mj_step` calls on the same model from the
same states. Prints `| metric | value | unit |` rows for BENCHMARKS.md.
"""

from __future__ import annotations

import sys
import time

import mujoco
import numpy as np

from envs.gym_env import TwoWheelGymEnv
from envs.robot import CONTROL_DT, load_model
from train.lqr import LQRPolicy


def main() -> None:
    steps = int(sys.argv[1]) if len(sys.argv) > 1 else 5000
    env = TwoWheelGymEnv("balance")
    lqr = LQRPolicy.build(load_model(), CONTROL_DT)
    obs, _ = env.reset(seed=0)
    env_s, states = 0.0, []
    for _ in range(steps):
        action = lqr.act(np, obs[None].astype(np.float64))[0]
        states.append((env.data.qpos.copy(), env.data.qvel.copy(), env.data.ctrl.copy()))
        t = time.perf_counter()
        obs, _, done, _, _ = env.step(action)
        env_s += time.perf_counter() - t
        if done:
            obs, _ = env.reset()
    model, data = env.model, mujoco.MjData(env.model)
    substeps = env.task_spec.substeps
    raw_s = 0.0
    for qpos, qvel, ctrl in states:
        data.qpos[:], data.qvel[:], data.ctrl[:] = qpos, qvel, ctrl
        t = time.perf_counter()
        for _ in range(substeps):
            mujoco.mj_step(model, data)
        raw_s += time.perf_counter() - t
    print(f"| gym_env_steps_per_s | {steps / env_s:,.0f} | env steps/s ({substeps} mj_step each), 1 thread |")
    print(f"| gym_raw_mj_step_per_s | {steps * substeps / raw_s:,.0f} | physics steps/s, 1 thread |")
    print(f"| gym_step_overhead_ratio | {env_s / raw_s:.2f} | env.step over its mj_step calls |")


if __name__ == "__main__":
    main()
