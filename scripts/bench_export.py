"""Latency of exported policies: one observation, one CPU thread, median over many calls.

    .venv/bin/python scripts/bench_export.py [--calls 10000] [--warmup 1000] [--hidden 128,128,128,128]

Exports a Brax-PPO MLP (random weights of brax's shapes: 21 -> hidden -> 2 * 4, swish), an SB3
PPO 'MlpPolicy' (SB3's defaults, untrained), `lqr` (the full model's legs beside `lqr-planar`'s
wheels), `lqr-planar` (Kalman filter and LQR) and `lqr-raw`, loads each file back with
torch.export.load and times one call on a [1, 21] float32 observation (and its state for the
filtered two, in and out), as a robot would call it.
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

from twowheel.envs import default_config  # noqa: E402
from twowheel.envs.robot import load_model  # noqa: E402
from twowheel.envs.task import ACTIONS, OBS_SIZE, TaskSpec  # noqa: E402
from twowheel.train.controllers.export import export  # noqa: E402
from twowheel.train.controllers.lqr import LQR  # noqa: E402
from twowheel.train.controllers.sb3_policy import SB3Policy  # noqa: E402
from twowheel.train.laws.by_name import LAWS  # noqa: E402
from twowheel.train.laws.mlp_torch import BraxMLP  # noqa: E402
from twowheel.train.runs import policy_file  # noqa: E402


def brax_params(hidden: tuple[int, ...], seed: int = 0) -> dict:
    """Numpy params (train.agents.brax_ppo.Params) with brax's layer shapes and lecun-uniform-like weights."""
    rng = np.random.default_rng(seed)
    sizes = [OBS_SIZE, *hidden, 2 * len(ACTIONS)]
    layers = {}
    for i, (n_in, n_out) in enumerate(zip(sizes, sizes[1:])):
        lim = np.sqrt(3.0 / n_in)
        layers[f"hidden_{i}"] = {
            "kernel": rng.uniform(-lim, lim, (n_in, n_out)).astype(np.float32),
            "bias": rng.normal(scale=0.1, size=n_out).astype(np.float32),
        }
    normalizer = {
        "mean": rng.normal(size=OBS_SIZE).astype(np.float32),
        "std": rng.uniform(0.5, 2.0, OBS_SIZE).astype(np.float32),
    }
    return {"normalizer": normalizer, "policy": {"params": layers}}


def latency_us(path: Path, calls: int, warmup: int, obs: torch.Tensor) -> float:
    """Median wall time of one call of the exported file, in microseconds."""
    module, meta = policy_file.load(path)
    inputs = (obs, torch.zeros(1, meta["state_size"])) if meta["state_size"] else (obs,)
    times = []
    with torch.no_grad():
        for _ in range(warmup):  # caches and allocator settle over the first calls
            module(*inputs)
        for _ in range(calls):
            t0 = time.perf_counter_ns()
            module(*inputs)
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

    cfg = default_config("balance")
    model = load_model()
    spec = TaskSpec.build(cfg, model)
    hidden = tuple(int(h) for h in args.hidden.split(","))
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        paths = {}
        paths["policy"] = Path(tmp) / "brax.pt2"
        meta = policy_file.make_meta(spec, ctrl_dt=cfg.ctrl_dt, kind="brax_ppo")
        policy_file.save(BraxMLP(brax_params(hidden), normalize=True), meta, paths["policy"])

        import gymnasium
        from stable_baselines3 import PPO

        from twowheel import envs  # noqa: F401  (registers TwoWheel-*)
        from twowheel.train.config import SB3PPO

        sb3 = PPO("MlpPolicy", gymnasium.make("TwoWheel-Balance-v0"), seed=0, device="cpu")
        paths["sb3"] = Path(tmp) / "sb3.pt2"
        export(SB3Policy("sb3", sb3, cfg, SB3PPO()), paths["sb3"])
        for name in LAWS:
            paths[name] = Path(tmp) / f"{name}.pt2"
            export(LQR(LAWS[name].build(model, cfg.ctrl_dt)), paths[name])

        obs = torch.zeros(1, OBS_SIZE)
        obs[0, 2] = -1.0  # upright gravity
        for key in ("policy", *LAWS, "sb3"):
            name = f"export_{key.replace('-', '_')}_latency_us"
            rows.append((name, latency_us(paths[key], args.calls, args.warmup, obs)))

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
