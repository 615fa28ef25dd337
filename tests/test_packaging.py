"""The distribution installs one top-level package, `twowheel`, and nothing called `envs` or `train`;
its command (twowheel/__main__.py) renders headless by default."""

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_installed_package_is_twowheel_only(tmp_path):
    src, site, outside = tmp_path / "src", tmp_path / "site", tmp_path / "outside"
    files = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True)
    for name in files.stdout.split():  # a copy: building writes build/ and egg-info beside the sources
        if name.startswith(("checkpoints/", "docs/")):
            continue
        (src / name).parent.mkdir(parents=True, exist_ok=True)
        (src / name).write_bytes((ROOT / name).read_bytes())
    pip = [sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--no-build-isolation", "--target"]
    subprocess.run([*pip, str(site), str(src)], check=True, capture_output=True)
    packages = [p.name for p in site.iterdir() if p.name != "bin" and not p.name.endswith(".dist-info")]
    assert packages == ["twowheel"]  # bin/ holds the console script
    assert (site / "twowheel" / "envs" / "assets" / "twowheel.xml").is_file()
    outside.mkdir()

    def run(code: str) -> subprocess.CompletedProcess:
        env = {"PYTHONPATH": str(site), "PATH": "/usr/bin:/bin", "JAX_PLATFORMS": "cpu"}
        return subprocess.run(
            [sys.executable, "-c", code], cwd=outside, env=env, capture_output=True, text=True
        )

    ok = run("import twowheel.envs, twowheel.train.cli; print(twowheel.envs.__file__)")
    assert ok.returncode == 0 and ok.stdout.startswith(str(site)), ok.stderr[-2000:]
    for name in ("envs", "train"):
        assert "No module named" in run(f"import {name}").stderr
    as_main = "runpy.run_module('twowheel', run_name='__main__')"  # as `python -m twowheel` runs it
    assert run(f"import runpy, sys; sys.argv = ['twowheel', '--help']; {as_main}").stdout.startswith(
        "usage: twowheel"
    )


def test_the_command_renders_headless_and_importing_the_library_sets_nothing():
    """`twowheel` (twowheel/__main__.py) sets MUJOCO_GL=egl where the user set none, before mujoco
    reads it; importing the command line module, as the tests and scripts do, changes no variable."""
    env = {k: v for k, v in os.environ.items() if k != "MUJOCO_GL"}
    command = (
        "import contextlib, io, sys; sys.argv = ['twowheel', '--help']; from twowheel.__main__ import main\n"
        "with contextlib.redirect_stdout(io.StringIO()): main()\n"
        "import mujoco; print(mujoco.GLContext.__module__)"
    )
    library = "import os, twowheel.train.cli; print(os.environ.get('MUJOCO_GL'))"
    for code, printed in ((command, "mujoco.egl"), (library, "None")):
        out = subprocess.run([sys.executable, "-c", code], env=env, cwd=ROOT, capture_output=True, text=True)
        assert out.stdout.strip() == printed, out.stderr[-2000:]
