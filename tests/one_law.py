"""One classical law on numpy, jitted jax and its exported torch program, stepped side by side."""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np
import torch

from twowheel.train.runs import policy_file


def step_three_backends(law, module: torch.nn.Module, meta: dict, obs: np.ndarray):
    """Step `law` (FilteredLQR or FullLQR) on numpy (float64), jitted jax and the exported
    `module` (float32) over obs [T, B, OBS], each carrying its own state; assert action and state
    agree within 1e-5 at every step. Returns the numpy states [T, B, S] and the last torch state."""
    step_jx = jax.jit(functools.partial(law.step, jnp))
    batch = obs.shape[1:2]
    state_np, state_jx = law.initial_state(np, batch), law.initial_state(jnp, batch)
    state_t = torch.zeros(*batch, meta["state_size"])
    states = []
    for o in obs:
        a_np, state_np = law.step(np, o.astype(np.float64), state_np)
        a_jx, state_jx = step_jx(jnp.asarray(o), state_jx)
        with torch.no_grad():
            commands, state_t = module(torch.as_tensor(o), state_t)
        np.testing.assert_allclose(policy_file.commands_to_actions(meta, commands.numpy()), a_np, atol=1e-5)
        np.testing.assert_allclose(np.asarray(a_jx), a_np, atol=1e-5)
        np.testing.assert_allclose(state_t.numpy(), state_np, atol=1e-5)
        np.testing.assert_allclose(np.asarray(state_jx), state_np, atol=1e-5)
        states.append(state_np)
    return np.stack(states), state_t
