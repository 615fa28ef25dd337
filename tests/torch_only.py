"""Running exported policy files in a process that has torch and nothing else of ours."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import numpy as np
import torch

BLOCKED = (
    "jax",
    "jaxlib",
    "brax",
    "flax",
    "optax",
    "stable_baselines3",
    "mujoco",
    "gymnasium",
    "scipy",
    "numpy",  # torch runs without it: the file must too
    "twowheel",
)

TORCH_ONLY = textwrap.dedent(
    """
    import sys
    BLOCKED = {blocked!r}
    for name in BLOCKED:
        sys.modules[name] = None  # `import name` now raises ImportError

    class Block:
        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] in BLOCKED:
                raise ImportError("blocked: " + name)
            return None

    sys.meta_path.insert(0, Block())
    for name in BLOCKED:
        try:
            __import__(name)
        except ImportError:
            pass
        else:
            raise SystemExit("guard failed for " + name)

    import json
    import torch

    obs_path, out_path, paths = sys.argv[1], sys.argv[2], sys.argv[3:]
    obs = torch.load(obs_path)  # [T, B, OBS]: T steps of B episodes
    out = {{}}
    for path in paths:
        extra = {{"meta.json": ""}}
        with open(path, "rb") as f:
            policy = torch.export.load(f, extra_files=extra).module()
        meta = json.loads(extra["meta.json"])
        assert meta == json.loads(open(path + ".json").read())
        assert obs.shape[-1] == meta["obs_size"] == 21
        state = torch.zeros(obs.shape[1], meta["state_size"])
        steps = []
        with torch.no_grad():
            for o in obs:
                if meta["state_size"]:
                    commands, state = policy(o, state)
                else:
                    commands = policy(o)
                steps.append(commands)
        out[path] = torch.stack(steps)
        print(meta["kind"], meta["ctrl_dt"], meta["state_size"])
    torch.save(out, out_path)
    leaked = [n for n in BLOCKED if sys.modules.get(n) is not None]
    assert not leaked, leaked
    """
)


def run_torch_only(paths: list, obs: np.ndarray, tmp_path) -> dict[str, np.ndarray]:
    """Commands [T, B, 4] of each exported file over obs [T, B, OBS], computed in a torch-only process."""
    script = tmp_path / "torch_only.py"
    script.write_text(TORCH_ONLY.format(blocked=BLOCKED))
    torch.save(torch.from_numpy(obs), tmp_path / "obs.pt")
    out_path = tmp_path / "out.pt"
    # -I: no PYTHONPATH, no cwd on sys.path, so the repo's packages are out of reach too
    proc = subprocess.run(
        [sys.executable, "-I", str(script), str(tmp_path / "obs.pt"), str(out_path), *map(str, paths)],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "deprecat" not in proc.stderr.lower(), proc.stderr[-3000:]
    return {p: v.numpy() for p, v in torch.load(out_path).items()}
