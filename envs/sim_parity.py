"""The open-loop scenario on which MJX and C MuJoCo are compared (tests/test_mjx_env.py, bench_solver).

Pitch is unstable, so open-loop agreement is measured on the motions that are not (heading, wheels,
legs, body height), from upright, where fore-aft symmetry keeps the body upright in both sims.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from . import sensors

# task.reset_state uniforms: upright, at rest, heading 0.6 pi, legs mid travel, no latency
UPRIGHT_START = np.array([0.5, 0.5, 0.5, 0.6, 0.5, 0.5, 0.0])


def turn_and_pump(c_env: Any, step: Callable[[Any, Any], Any], state: Any, steps: int = 75) -> np.ndarray:
    """[heading, wheel, leg, height] worst |C - MJX|, turning on the spot while the legs pump.

    `c_env` is a TwoWheelGymEnv and `state` an MJX env state at the same start; `step` is the MJX
    env's (jitted) step. Both get the same actions, `steps` control steps (1.5 s at 50 Hz).
    """
    import jax.numpy as jnp  # lazy: the C MuJoCo side runs without jax

    lay, worst = c_env.task_spec.layout, np.zeros(4)
    for k in range(steps):
        turn, legs = 0.4 * np.sin(k / 8), 0.8 * np.sin(k / 5)
        action = np.array([turn, -turn, legs, legs])
        c_env.step(action)
        state = step(state, jnp.asarray(action, jnp.float32))
        q_c, q_j = c_env.data.qpos, np.asarray(state.pipeline_state.qpos)
        yaw_c, yaw_j = (sensors.pitch_roll_yaw(np, q[3:7])[2] for q in (q_c, q_j))
        diff = [
            abs(sensors.wrap_angle(np, yaw_c - yaw_j)),
            np.abs(q_c[lay.wheel_qpos] - q_j[lay.wheel_qpos]).max(),
            np.abs(q_c[lay.leg_qpos] - q_j[lay.leg_qpos]).max(),
            abs(q_c[2] - q_j[2]),
        ]
        worst = np.maximum(worst, diff)
    return worst
