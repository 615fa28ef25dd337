"""Latency of exported policies: one observation, one CPU thread, median over many calls.

    .venv/bin/python scripts/bench_export.py [--calls 10000] [--warmup 1000] [--hidden 128,128,128,128]

Exports a Brax-PPO MLP (random weights of brax's shapes: 21 -> hidden -> 2 * 4, swish), an SB3
PPO 'MlpPolicy' (SB3's defaults, untrained) and the LQR, loads each file back with
torch.jit.load and times `module(obs)` on a [1, 21] float32 observation, as a robot would call it.
Prints `| metric | value | unit |`.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from twowheel.envs.robot import load_model  # noqa: E402
from twowheel.envs.task import ACTIONS, OBS_SIZE, TaskSpec  # noqa: E402
from twowheel.envs.tasks.common import base_config  # noqa: E402
from twowheel.train import export  # noqa: E402


def brax_description(hidden: tuple[int, ...], seed: int = 0) -> dict:
    """A policy_to_numpy description with brax's layer shapes and lecun-uniform-like weights."""
    rng = np.random.default_rng(seed)
    sizes = [OBS_SIZE, *hidden, 2 * len(ACTIONS)]
    layers = []
    for n_in, n_out in zip(sizes, sizes[1:]):
        lim = np.sqrt(3.0 / n_in)
        layers.append(
            {
                "kernel": rng.uniform(-lim, lim, (n_in, n_out)).astype(np.float32),
                "bias": rng.normal(scale=0.1, size=n_out).astype(np.float32),
            }
        )
    return {
        "obs_mean": rng.normal(size=OBS_SIZE).astype(np.float32),
        "obs_std": rng.uniform(0.5, 2.0, OBS_SIZE).astype(np.float32),
        "layers": layers,
        "activation": "swish",
        "act_size": len(ACTIONS),
        "action": "tanh(out[..., :act_size])",
    }


def latency_us(path: Path, calls: int, warmup: int, obs: torch.Tensor) -> float:
    """Median wall time of one call of the exported file, in microseconds."""
    module = torch.jit.load(str(path))
    times = []
    with torch.no_grad():
        for _ in range(warmup):  # the profiling executor specializes over the first calls
            module(obs)
        for _ in range(calls):
            t0 = time.perf_counter_ns()
            module(obs)
            times.append(time.perf_counter_ns() - t0)
    return statistics.median(times) / 1e3


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calls", type=int, default=10_000)
    ap.add_argument("--warmup", type=int, default=1_000)
    ap.add_argument("--hidden", default="128,128,128,128", help="brax policy_hidden")
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    torch.set_num_interop_threads(1)

    cfg = base_config()
    model = load_model()
    spec = TaskSpec.build(cfg, model)
    hidden = tuple(int(h) for h in args.hidden.split(","))
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        paths = {}
        paths["policy"] = Path(tmp) / "brax.pt"
        export.export_controller(
            "brax", brax_description(hidden), paths["policy"], ctrl_dt=cfg["ctrl_dt"], spec=spec
        )

        import gymnasium
        from stable_baselines3 import PPO

        from twowheel import envs  # noqa: F401  (registers TwoWheel-*)
        from twowheel.train.lqr import LQRPolicy

        sb3 = PPO("MlpPolicy", gymnasium.make("TwoWheel-Balance-v0"), seed=0, device="cpu")
        paths["sb3"] = Path(tmp) / "sb3.pt"
        export.export_controller("sb3", sb3, paths["sb3"], ctrl_dt=cfg["ctrl_dt"], spec=spec)
        paths["lqr"] = Path(tmp) / "lqr.pt"
        lqr = LQRPolicy.build(model, cfg["ctrl_dt"])
        export.export_controller("lqr", lqr, paths["lqr"], ctrl_dt=cfg["ctrl_dt"], spec=spec)

        obs = torch.zeros(1, OBS_SIZE)
        obs[0, 2] = -1.0  # upright gravity
        for key in ("policy", "lqr", "sb3"):
            rows.append((f"export_{key}_latency_us", latency_us(paths[key], args.calls, args.warmup, obs)))

    print(
        f"<!-- torch {torch.__version__}, 1 thread, [1, {OBS_SIZE}] obs, median of {args.calls} calls; "
        f"brax hidden {list(hidden)}, sb3 default MlpPolicy -->"
    )
    print("| metric | value | unit |")
    print("| --- | --- | --- |")
    for name, value in rows:
        print(f"| {name} | {value:.1f} | us |")


if __name__ == "__main__":
    main()
