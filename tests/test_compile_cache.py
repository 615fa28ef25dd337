"""A second launch of one config loads its training step from JAX's persistent cache.

Two tiny `twowheel train` launches of one config, each its own process, on one cache folder that
starts empty. The first is conftest.py's cold_brax_run (test_cli_train's run): it compiles the
training step (brax_loop's `jit(_training_step)`, which holds no host callback, so JAX writes it
to the cache). The second, here, loads it, and skips the final export and eval. Both train the
same numbers: the cached program is the compiled one.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from tiny import BRAX, TIMING

from twowheel.train.runs.metrics import read_metrics

ROOT = Path(__file__).resolve().parents[1]
LAUNCH = """
    import sys
    from twowheel.train import cli, launch
    launch.finish = lambda run, result: None  # the training alone: no export, no eval
    sys.exit(cli.main(["train", "configs/balance_quick.yaml", *sys.argv[1:]]))
"""


def launch(run_dir: Path, cache: Path) -> None:
    """`twowheel train` of cold_brax_run's config in a fresh process, on the cache folder `cache`."""
    env = {**os.environ, "JAX_COMPILATION_CACHE_DIR": str(cache)}
    out = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(LAUNCH), *BRAX, "--run-dir", str(run_dir)],
        capture_output=True,
        text=True,
        cwd=ROOT,
        env=env,
        timeout=900,
    )
    assert out.returncode == 0, out.stderr[-3000:]


@pytest.mark.slow
def test_a_second_launch_loads_the_training_step_and_trains_the_same(cold_brax_run, tmp_path: Path) -> None:
    launch(tmp_path / "second", cold_brax_run.cache)
    first, second = cold_brax_run.metrics, read_metrics(tmp_path / "second")
    cold, warm = first[-1]["step_compile_s"], second[-1]["step_compile_s"]
    # measured on 2 CPU cores: 20-70 s cold, about 1 s to load (the target: at most a fifth)
    assert warm <= 0.2 * cold, (cold, warm)
    assert second[-1]["compile_s"] < first[-1]["compile_s"]
    assert [r["step"] for r in second] == [r["step"] for r in first]
    for a, b in zip(first, second, strict=True):  # determinism on the CPU: the same numbers logged
        assert {k: v for k, v in a.items() if k not in TIMING} == {
            k: v for k, v in b.items() if k not in TIMING
        }
