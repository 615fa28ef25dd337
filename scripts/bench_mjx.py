"""Throughput: raw vmapped mjx.step on the robot model against our env's step, at several batch sizes.

Prints `| metric | value | unit |` rows (metric names as in BENCHMARKS.md). Usage:
    python scripts/bench_mjx.py [BATCH ...] [--opt NAME=VALUE ...]
    python scripts/bench_mjx.py --ppo CONFIG [KEY=VALUE ...]
BATCH defaults to 256 on CPU, 4096 32768 on GPU. `--opt` overrides a solver option of the compiled
model (mjOption field: iterations=2, ls_iterations=4, cone=pyramidal, ...) to measure what it pays.

`--ppo` trains the config's Brax PPO (no checkpoints, no report) on the env training builds
(agents/brax_run.make_env: the config's policy stack around it) first, so its JIT meets the
compilation cache as a launch would, then measures the raw physics and that env's step at the
config's `num_envs` and `unroll_length` in the same process: the ratio of PPO's env steps/s to the
raw physics' (`ppo_physics_ceiling_ratio`) is never taken across machines.
"""

import argparse
import copy
import time

import jax
import jax.numpy as jnp
import mujoco
from mujoco import mjx

from twowheel import envs
from twowheel.envs import terrain
from twowheel.envs.mjx_env import TwoWheelEnv
from twowheel.envs.wrappers import wrap_for_training
from twowheel.train.agents import brax_ppo, brax_run
from twowheel.train.config import ConfigError, load_config


def timed(fn, state, reps: int) -> float:
    state = fn(state)  # compile
    jax.block_until_ready(state)
    t0 = time.perf_counter()
    for _ in range(reps):
        state = fn(state)
    jax.block_until_ready(state)
    return time.perf_counter() - t0


def bench(env, batch: int, unroll: int = 20, reps: int = 5) -> tuple[float, float]:
    """(raw physics steps/s, env steps/s) at `batch`, each over `unroll` control steps."""
    keys = jax.random.split(jax.random.PRNGKey(0), batch)
    state = jax.jit(jax.vmap(env.reset))(keys)
    model, substeps = env.mjx_model, env.spec.substeps

    @jax.jit
    def raw(data):
        def body(d, _):
            return jax.vmap(mjx.step, in_axes=(None, 0))(model, d), None

        return jax.lax.scan(body, data, None, length=unroll * substeps)[0]

    @jax.jit
    def env_steps(s):
        def body(s, _):
            return jax.vmap(env.step)(s, jnp.zeros((batch, env.action_size))), None

        return jax.lax.scan(body, s, None, length=unroll)[0]

    n = batch * unroll * reps
    return n * substeps / timed(raw, state.pipeline_state, reps), n / timed(env_steps, state, reps)


_ENUMS = {"cone": (mujoco.mjtCone, "mjCONE_"), "solver": (mujoco.mjtSolver, "mjSOL_"),
          "integrator": (mujoco.mjtIntegrator, "mjINT_")}  # fmt: skip


def with_options(model: mujoco.MjModel, options: list[str]) -> mujoco.MjModel:
    """A copy of `model` with mjOption fields set from NAME=VALUE (enums by name, e.g. cone=pyramidal)."""
    model = copy.deepcopy(model)
    for item in options:
        name, value = item.split("=", 1)
        if name in _ENUMS:
            enum, prefix = _ENUMS[name]
            setattr(model.opt, name, getattr(enum, prefix + value.upper()))
        else:
            setattr(model.opt, name, type(getattr(model.opt, name))(value))
    return model


def ppo(config: str, overrides: list[str], ceiling: bool = True) -> None:
    """Rows of a PPO training of `config`, then of the physics ceiling at its batch (see module doc)."""
    try:
        cfg = load_config(config, overrides)
    except ConfigError as e:
        raise SystemExit(f"bench_mjx: {e}") from None
    hp = cfg.train
    env = brax_run.make_env(cfg)
    print(f"backend {jax.default_backend()} {jax.devices()[0].device_kind}, jax {jax.__version__}; {config}")
    t0 = time.perf_counter()
    result = brax_ppo.train(
        env, hp, seed=cfg.seed, episode_length=hp.episode_length, checkpoint_cb=None,
        progress_cb=lambda p: print(f"  step {p['step']:,d}  {p['steps_per_s']:,.0f} steps/s", flush=True),
        wrap_env_fn=wrap_for_training,
    )  # fmt: skip
    ppo_sps, wall, n = result.step / result.train_s, time.perf_counter() - t0, hp.num_envs
    print(f"| ppo_{cfg.task}_env_steps_per_s | {ppo_sps:,.0f} | env steps/s, training only, {n} envs |")
    print(f"| ppo_train_jit_seconds | {result.train_jit_s:.1f} | s, compiling the training step |")
    print(f"| ppo_compile_seconds | {result.compile_s:.1f} | s, every compile of the run |")
    print(f"| ppo_wall_seconds | {wall:.1f} | s, {result.step:,d} env steps |", flush=True)
    if not ceiling:
        return
    raw, env_sps = bench(env, n, unroll=hp.unroll_length)
    ceiling, substeps = raw / env.spec.substeps, env.spec.substeps
    print(f"| mjx_raw_env_steps_per_s_b{n} | {ceiling:,.0f} | env steps/s of raw mjx.step |")
    print(f"| mjx_env_steps_per_s_b{n} | {env_sps:,.0f} | env steps/s as PPO's env ({substeps} substeps) |")
    print(f"| ppo_physics_ceiling_ratio | {ppo_sps / ceiling:.3f} | PPO over raw physics, same batch |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("values", nargs="*", metavar="BATCH | KEY=VALUE", help="batch sizes (--ppo: overrides)")
    ap.add_argument("--opt", action="append", default=[], metavar="NAME=VALUE")
    ap.add_argument("--ppo", metavar="CONFIG", help="train CONFIG, then time the physics at its batch")
    ap.add_argument("--no-ceiling", action="store_true", help="with --ppo: skip the physics ceiling")
    args = ap.parse_args()
    if args.ppo:
        return ppo(args.ppo, args.values, ceiling=not args.no_ceiling)
    gpu = jax.default_backend() == "gpu"
    batches = [int(b) for b in args.values] or ([4096, 32768] if gpu else [256])
    cfg = envs.default_config("balance")
    env = TwoWheelEnv(cfg, with_options(terrain.model_for(cfg), args.opt))
    shown = ", ".join(args.opt) or "the model's own options"
    print(f"backend {jax.default_backend()} {jax.devices()[0].device_kind}, jax {jax.__version__}; {shown}")
    for batch in batches:
        raw, env_sps = bench(env, batch)
        print(f"| mjx_raw_steps_per_s_b{batch} | {raw:,.0f} | physics steps/s |")
        print(
            f"| mjx_env_steps_per_s_b{batch} | {env_sps:,.0f} | env steps/s ({env.spec.substeps} substeps) |",
            flush=True,
        )


if __name__ == "__main__":
    main()
