"""Array helpers shared by the task code, for numpy and jax.numpy alike."""

from __future__ import annotations

from typing import Any

import numpy as np

Array = Any


def written(base: Array, parts: list[tuple[tuple, Array]]) -> Array:
    """`base` with base[..., *index] = value for each (index, value): functional in jax, a copy in numpy."""
    if hasattr(base, "at"):
        for index, value in parts:
            base = base.at[(Ellipsis, *index)].set(value)
        return base
    out = np.array(base)
    for index, value in parts:
        out[(Ellipsis, *index)] = value
    return out
