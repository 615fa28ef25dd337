"""The two jax functions brax 0.14.2 calls and jax >= 0.10 removed, and the pmap that matches them,
for the one `ppo.train` call.

brax 0.14.2 calls `jax.device_put_replicated` (ppo/sac/apg train, training/pmap.py); jax 0.10
removed it and `jax.device_put_sharded`, and brax has no argument to place its training state
otherwise (docs/brax.md). `patched()` sets each one only where this jax lacks it, for the block,
and removes it after: on the pinned jax 0.9.2 it does nothing, and no other code sees a change.
`matching_pmap()` picks, through jax's public config, the pmap whose outputs are laid out as the
training state was placed, so that brax's training epoch compiles once.
"""

from __future__ import annotations

import contextlib
import warnings
from collections.abc import Iterator, Sequence
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

# brax pmaps with axis_name 'i'; pmap (jit + shard_map since jax 0.8) returns arrays laid out as
# NamedSharding(Mesh(devices, ('i',)), P('i')). Inputs placed the same way hit the same cache
# entry as pmap's own outputs, so brax's training epoch compiles once, not twice.
PMAP_AXIS = "i"
_NAMES = ("device_put_replicated", "device_put_sharded")


def _sharding(devices: Sequence[Any]) -> NamedSharding:
    """Sharding that brax's pmap gives its outputs."""
    return NamedSharding(Mesh(np.asarray(list(devices)), (PMAP_AXIS,)), PartitionSpec(PMAP_AXIS))


def _strong(leaf: Any) -> jax.Array:
    """Leaf as an array without weak type (pmap outputs have none; weak inputs recompile)."""
    leaf = jnp.asarray(leaf)
    return leaf.astype(leaf.dtype)


def device_put_replicated(x: Any, devices: Sequence[Any]) -> Any:
    """Stack a copy of `x` per device along a new leading axis, placed like a pmap output."""
    if not devices:
        raise ValueError("device_put_replicated needs a non-empty sequence of devices")
    sharding, n = _sharding(devices), len(devices)

    def put(leaf: Any) -> jax.Array:
        leaf = _strong(leaf)
        return jax.device_put(jnp.broadcast_to(leaf[None], (n, *leaf.shape)), sharding)

    return jax.tree.map(put, x)


def device_put_sharded(shards: Sequence[Any], devices: Sequence[Any]) -> Any:
    """Stack one pytree per device along a new leading axis, placed like a pmap output."""
    if len(shards) != len(devices):
        raise ValueError(f"{len(shards)} shards for {len(devices)} devices")
    sharding = _sharding(devices)
    return jax.tree.map(lambda *xs: jax.device_put(jnp.stack([_strong(v) for v in xs]), sharding), *shards)


def _has(name: str) -> bool:
    """Whether jax still provides `name` (deprecated ones warn on access; ignore that here)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return hasattr(jax, name)


@contextlib.contextmanager
def patched() -> Iterator[list[str]]:
    """Within the block, each shim whose jax API is missing is set on `jax`; yields the names set.

    On exit each is removed again, so jax is as released outside the block (a name jax lacks is in
    no module dict: there is nothing of jax's own to put back).
    """
    missing = [name for name in _NAMES if not _has(name)]
    for name in missing:
        setattr(jax, name, _SHIMS[name])
    try:
        yield missing
    finally:
        for name in missing:
            delattr(jax, name)


# jax 0.9.2's pmap runs as jit + shard_map under this setting (on by default); off, it is the
# legacy pmap. Newer jax may drop the setting: then there is one pmap and nothing to choose.
SHMAP_PMAP = "jax_pmap_shmap_merge"


@contextlib.contextmanager
def matching_pmap() -> Iterator[bool]:
    """Within the block, the pmap whose outputs jax's own device_put_replicated matches; yields
    whether a setting changed (restored on exit).

    jax 0.9.2's own device_put_replicated places brax's training state as the legacy pmap returns
    its outputs, not as the shard_map pmap does, so under the default (shard_map) pmap the training
    epoch compiles a second time at the second epoch: 2 x 7.8 s on the tests' pendulum, against
    6.2 s once under the legacy pmap (docs/experiments.md E106). Where jax lacks the function, the
    shims above place the state as the shard_map pmap returns it, and this changes nothing.
    """
    change = all(_has(name) for name in _NAMES) and SHMAP_PMAP in jax.config.values
    before = jax.config.values.get(SHMAP_PMAP)
    with warnings.catch_warnings():  # jax 0.9 deprecates the setting: it is for jax < 0.10 alone
        warnings.simplefilter("ignore", DeprecationWarning)
        if change:
            jax.config.update(SHMAP_PMAP, False)
        try:
            yield change
        finally:
            if change:
                jax.config.update(SHMAP_PMAP, before)


_SHIMS = {"device_put_replicated": device_put_replicated, "device_put_sharded": device_put_sharded}
