"""twowheel: a training stack for a two-wheeled wheel-legged robot.

Installed, the repository's `envs/` and `train/` folders are `twowheel.envs` (the robot, its
analytic model, its tasks on MJX and C MuJoCo) and `twowheel.train` (controllers: training,
evaluation, export, the `twowheel` command). This file is the package's root; it sits at the
repository's top so the two folders stay where they are.
"""

import contextlib
import importlib.abc
import importlib.util
import io
import sys


class _QuietWarpProbe(importlib.abc.MetaPathFinder):
    """Imports `mujoco.mjx.warp` with its stdout captured.

    MJX probes for its optional Warp backend at import and prints "Failed to import warp" when it
    is absent, which it is here by design: this stack runs MJX's JAX backend. The probe's result is
    unchanged (MJX still knows Warp is missing); only the two lines a user cannot act on are dropped.
    """

    def find_spec(self, name, path, target=None):
        if name != "mujoco.mjx.warp":
            return None
        sys.meta_path.remove(self)
        spec = importlib.util.find_spec(name)
        if spec is not None and spec.loader is not None:
            exec_module = spec.loader.exec_module

            def quiet(module):
                with contextlib.redirect_stdout(io.StringIO()):
                    exec_module(module)

            spec.loader.exec_module = quiet
        return spec


if "mujoco.mjx.warp" not in sys.modules:
    sys.meta_path.insert(0, _QuietWarpProbe())
