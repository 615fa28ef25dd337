"""What the solver caps cost in accuracy: MJX against C MuJoCo, and C MuJoCo against a converged solve.

    python scripts/bench_solver.py ITERATIONS LS_ITERATIONS

Prints one `| metric | value | unit |` row each (pair it with `bench_mjx.py --opt` for the speed):
- the open-loop scenario of envs/sim_parity.py (turning on the spot while the legs pump, 1.5 s,
  same start in both sims): worst heading, wheel angle, leg and body-height difference;
- the LQR driving at 0.8 m/s while turning, 5 s, in C MuJoCo at these caps against the same run at
  100 iterations (tolerance 1e-12): worst base x difference.
"""

import sys

import jax
import jax.numpy as jnp
import numpy as np

from twowheel import envs
from twowheel.envs.gym_env import TwoWheelGymEnv
from twowheel.envs.robot import CONTROL_DT, load_model
from twowheel.envs.sim_parity import UPRIGHT_START, turn_and_pump
from twowheel.train.laws.lqr import LQRPolicy

CLEAN = {"randomize": False, "push_interval_s": 0.0, "latency_substeps_max": 0, "command_resample_s": 0.0}


def mjx_vs_c(caps: dict) -> np.ndarray:
    """[heading, wheel, leg, height] worst |MJX - C| over the open-loop scenario."""
    cfg = {**CLEAN, **caps, "obs_noise": {k: 0.0 for k in envs.default_config("balance").obs_noise}}
    env, c_env = envs.make("balance", **cfg), TwoWheelGymEnv("balance", **cfg)
    c_env.reset(seed=0, options={"start": UPRIGHT_START, "model": np.full(11, 0.5), "command": np.zeros(3)})
    state = jax.jit(env.reset_with)(
        jax.random.PRNGKey(0), jnp.asarray(UPRIGHT_START), jnp.full(11, 0.5), jnp.asarray(c_env.command)
    )
    return turn_and_pump(c_env, jax.jit(env.step), state)


def c_drift(caps: dict) -> float:
    """Worst |x - x_converged| [m] of the LQR driving for 5 s in C MuJoCo."""
    lqr = LQRPolicy.build(load_model(), CONTROL_DT)
    runs = []
    for converged in (False, True):
        env = TwoWheelGymEnv("drive", **CLEAN, **caps)
        if converged:
            env.model.opt.iterations, env.model.opt.ls_iterations, env.model.opt.tolerance = 100, 50, 1e-12
        obs, _ = env.reset(seed=0, options={"start": UPRIGHT_START, "command": np.array([0.8, 0.6, 0.08])})
        xs = []
        for _ in range(250):
            obs, *_ = env.step(lqr.act(np, obs[None].astype(np.float64))[0])
            xs.append(env.data.qpos[0])
        runs.append(np.array(xs))
    return float(np.abs(runs[0] - runs[1]).max())


def main() -> None:
    caps = {"solver_iterations": int(sys.argv[1]), "solver_ls_iterations": int(sys.argv[2])}
    name = f"it{sys.argv[1]}_ls{sys.argv[2]}"
    worst = mjx_vs_c(caps)
    diffs = f"{worst[0]:.2g} rad, {worst[1]:.2g} rad, {worst[2]:.2g} m, {worst[3]:.2g} m"
    print(f"| solver_{name}_mjx_vs_c | {diffs} | worst heading, wheel, leg, height difference, open loop |")
    print(f"| solver_{name}_c_drift | {c_drift(caps):.2g} | m, worst base x against 100 iterations |")


if __name__ == "__main__":
    main()
