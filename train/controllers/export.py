"""`twowheel export`: any Controller -> the policy file that needs only torch (train/runs/policy_file.py).

The controller gives its torch form (Controller.to_torch) and its description; the task it acts in
gives the observation layout and the action scaling that travel with the file.
"""

from __future__ import annotations

import os
from typing import Any

from ...envs import robot
from ...envs.task import TaskSpec
from ..runs import policy_file
from .base import Controller


def export(ctrl: Controller, out: str | os.PathLike) -> dict[str, Any]:
    """Write `ctrl` at `out` (and `<out>.json`), only once everything checked out; returns the metadata."""
    module = ctrl.to_torch()  # ControllerError for what has no torch form of its own (an exported file)
    desc = ctrl.describe()
    spec = TaskSpec.build(desc["env"], robot.load_model())
    keys = ("network", "state_size", "obs_history", "in_loop", "checkpoint_step")
    extra = {k: desc[k] for k in keys if k in desc}
    meta = policy_file.make_meta(spec, ctrl_dt=desc["ctrl_dt"], kind=ctrl.kind, **extra)
    return policy_file.save(module, meta, out)
