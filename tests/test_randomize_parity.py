"""Every randomized parameter has the same effect in MJX and C MuJoCo, at both ends of its range.

One env config spans every draw (and the delay line's longest latency); each episode moves one
draw to an end of its range, the rest at mid range. Both simulators take the same episodes from a
6 deg tilt, noise off, through two control steps of the same actions (short: the open-loop pitch
is unstable, and a long rollout compares the sims' own drift): the wheels at the motors' limit
(traction, motor strength, latency), one leg stepped a little (servo stiffness) and one far (its
force limit). The draw's effect is the change of the velocities and the gyro's reading from the
mid-range episode's; a draw one simulator ignored (the COM shift in C MuJoCo, once) leaves the
two effects apart by the whole effect.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from twowheel import envs
from twowheel.envs import randomize, sensors, task
from twowheel.envs.cpu_batch import CpuBatch

LATENCY_MAX = 6  # physics steps: past one control period (4), through the delay line
ENV = {
    "randomize": True,
    "push_interval_s": 0.0,
    "obs_noise": {k: 0.0 for k in envs.default_config("balance").obs_noise},
    "mass_scale": 0.3,
    "com_shift": 0.04,
    "friction": [0.35, 1.2],
    "motor_strength": [0.6, 1.1],
    "leg_stiffness": [0.6, 1.2],
    "leg_force": [0.3, 0.6],
    "gyro_bias": 0.1,
    "latency_substeps_max": LATENCY_MAX,
}
STEPS = 3  # control steps: the latency of LATENCY_MAX reaches into the second
# Open-loop actions by excitation: the wheels at 2 N m (one easing off) and the legs stepped apart;
# both legs a little (the servo's stiffness, under its force limit); both far (at the limit).
ACTIONS = {
    "drive": lambda k: [0.25, 0.25 - 0.1 * k, 0.1, 0.6],
    "stiffness": lambda k: [0.0, 0.0, 0.15, 0.15],
    "force": lambda k: [0.0, 0.0, 0.8, 0.8],
}
_KIND = {"leg_stiffness": "stiffness", "leg_force": "force"}
# (label, excitation, robot draw index or "latency", uniform); "mid/<excitation>": the reference
CASES = [(f"mid/{kind}", kind, None, 0.5) for kind in ACTIONS]
CASES += [
    (f"{d}={u:g}", _KIND.get(d, "drive"), i, u)
    for i, d in enumerate(randomize.ROBOT_DRAWS)
    if d != "noise_scale"
    for u in (0.0, 1.0)
]
CASES += [(f"latency={LATENCY_MAX}", "drive", "latency", 1.0)]  # the mid episodes have none
LABELS = [c[0] for c in CASES]
# |MJX effect - C effect| / |C effect|, measured: 0.01-0.25 for most draws; 0.5-0.6 where the
# wheels slip (mass -30%, friction 1.2 against the mid-range 0.78) or the servo's stiffness acts
# alone, and MJX's 3-iteration float32 solver resolves the contact differently from C MuJoCo's.
TOLERANCE = 0.75


def _episodes():
    """(start [B, RESET_UNIFORMS], model_u [B, UNIFORMS]): 6 deg of tilt at a heading, each case's draw."""
    start = np.tile([0.5 + 6 / 30, 0.5, 0.5, 0.6, 0.5, 0.5, 0.0], (len(CASES), 1))
    model_u = np.full((len(CASES), randomize.UNIFORMS), 0.5)
    model_u[:, randomize.ROBOT_UNIFORMS :] = (0.0, 0.0, 0.0, 0.5, 0.0)  # flat, no bumps
    for row, (_, _, index, u) in enumerate(CASES):
        if index == "latency":
            start[row, 6] = u
        elif index is not None:
            model_u[row, index] = u
    return start, model_u


def _actions(k: int) -> np.ndarray:
    """[B, 4] every episode's open-loop action at step k."""
    return np.array([ACTIONS[kind](k) for _, kind, *_ in CASES])


def _state(qpos, obs):
    """[B, 12] what the comparison looks at: base xy, pitch, roll, heading, legs, wheels [m, rad],
    the gyro's (scaled) reading."""
    pitch, roll, yaw = sensors.pitch_roll_yaw(np, qpos[:, 3:7])
    lay = task.TaskSpec.build(envs.resolve_config("balance", ENV), envs.robot.load_model()).layout
    angles = np.stack([pitch, roll, yaw], 1)
    gyro = obs[:, task.obs_slices()["gyro"]]
    return np.concatenate(
        [qpos[:, :2], angles, qpos[:, lay.leg_qpos], 0.08 * qpos[:, lay.wheel_qpos], gyro], axis=1
    )


@pytest.fixture(scope="module")
def rollouts():
    """(C MuJoCo, MJX) states [T, B, nv + 3] of every case."""
    cfg = envs.resolve_config("balance", ENV)
    start, model_u = _episodes()
    command = np.tile([0.0, 0.0, 0.08], (len(CASES), 1))

    batch = CpuBatch(cfg, len(CASES))
    options = [{"start": s, "model": m, "command": command[0]} for s, m in zip(start, model_u)]
    obs = batch.reset(range(len(CASES)), options)
    c_states = []
    for k in range(STEPS):
        obs, *_ = batch.step(_actions(k))
        c_states.append(_state(batch.qpos, obs))

    env = envs.make(cfg)
    keys = jax.random.split(jax.random.PRNGKey(0), len(CASES))
    f32 = jnp.float32
    state = jax.jit(jax.vmap(env.reset_with))(
        keys, jnp.asarray(start, f32), jnp.asarray(model_u, f32), jnp.asarray(command, f32)
    )
    step = jax.jit(jax.vmap(env.step))
    j_states = []
    for k in range(STEPS):
        state = step(state, jnp.asarray(_actions(k), f32))
        j_states.append(_state(np.asarray(state.pipeline_state.qpos, np.float64), np.asarray(state.obs)))
    return np.stack(c_states), np.stack(j_states)


def _effects(rollouts, case: str) -> tuple[np.ndarray, np.ndarray]:
    """The draw's effect [T * (nv + 3)] in C MuJoCo and in MJX: its states less the mid-range episode's."""
    c, j = rollouts
    row = LABELS.index(case)
    mid = LABELS.index(f"mid/{CASES[row][1]}")
    return (c[:, row] - c[:, mid]).ravel(), (j[:, row] - j[:, mid]).ravel()


@pytest.mark.parametrize("case", [label for label in LABELS if not label.startswith("mid/")])
def test_each_draw_moves_both_simulators_alike(rollouts, case):
    """The draw's effect (its episode less the mid-range one, in each simulator) is clear in C
    MuJoCo, and MJX's is the same within TOLERANCE of its size (a draw one of them ignores: 1)."""
    effect_c, effect_j = _effects(rollouts, case)
    size, gap = np.linalg.norm(effect_c), np.linalg.norm(effect_c - effect_j)
    assert size > 0.01, f"{case}: the draw changes nothing in C MuJoCo ({size:.4f})"
    assert gap < TOLERANCE * size, f"{case}: its effect in MJX is {gap:.4f} from C MuJoCo's {size:.4f}"


def test_the_sensor_draws_scale_the_noise_and_bias_the_gyro_alike():
    """Noise level and gyro bias: the same observation errors from both simulators' resets."""
    cfg = envs.resolve_config("balance", {"obs_noise_scale": [1.0, 3.0], "gyro_bias": 0.1})
    n = 400
    start = np.tile([0.5, 0.5, 0.5, 0.6, 0.5, 0.5, 0.0], (n, 1))
    gyro = slice(randomize.ROBOT_DRAWS.index("gyro_bias_x"), randomize.ROBOT_DRAWS.index("gyro_bias_z") + 1)
    noise = randomize.ROBOT_DRAWS.index("noise_scale")
    model_u = np.full((n, randomize.UNIFORMS), 0.5)
    model_u[:, randomize.ROBOT_UNIFORMS :] = (0.0, 0.0, 0.0, 0.5, 0.0)
    model_u[: n // 2, noise], model_u[n // 2 :, noise] = 0.0, 1.0
    model_u[:, gyro] = 1.0  # +0.1 rad/s on every axis
    command = np.tile([0.0, 0.0, 0.08], (n, 1))
    batch = CpuBatch(cfg, n)
    obs_c = batch.reset(
        range(n), [{"start": s, "model": m, "command": command[0]} for s, m in zip(start, model_u)]
    )
    env = envs.make(cfg)
    f32 = jnp.float32
    state = jax.jit(jax.vmap(env.reset_with))(
        jax.random.split(jax.random.PRNGKey(1), n),
        jnp.asarray(start, f32),
        jnp.asarray(model_u, f32),
        jnp.asarray(command, f32),
    )
    sl = task.obs_slices()["gyro"]
    spec = batch.spec
    for obs in (obs_c, np.asarray(state.obs)):
        err = obs[:, sl] / spec.obs_scale[sl] - 0.0  # the robot starts at rest: the reading is all error
        bias = err.mean(axis=0)
        np.testing.assert_allclose(bias, 0.1, atol=0.02)
        ratio = err[n // 2 :].std() / err[: n // 2].std()
        assert 2.4 < ratio < 3.6, ratio
