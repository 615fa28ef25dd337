"""The classical laws by controller name, one mapping for the eval controllers (controllers/lqr.py)
and the law in a policy's loop (laws/in_loop.py, which takes the filtered ones:
registry.IN_LOOP_LAWS). The names, and which class each one builds, are train/config/registry.py's LAWS."""

from __future__ import annotations

from ..config import registry
from .estimator import FilteredLQR
from .full_lqr import FullLQR
from .lqr import LQRPolicy

Law = FullLQR | FilteredLQR | LQRPolicy
LAWS: dict[str, type[Law]] = {name: registry.resolve(law.law) for name, law in registry.LAWS.items()}


def law_name(law: Law) -> str:
    """The controller name of a built law (a key of LAWS)."""
    return next(n for n, t in LAWS.items() if isinstance(law, t))
