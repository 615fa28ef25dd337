"""One control step of the task, written once for both simulators: the carry and the transition.

A simulator steps the physics (latency, substeps) and draws its events (pushes, command
resamples) from its own random source; everything after that is `transition`, over the array
namespace `xp`: jax.numpy per env under vmap in the MJX env, numpy over a batch in the C MuJoCo
one (envs/cpu_batch.py). The carry is what the task keeps between steps besides the physics; the
step's reward terms and termination are its task's (envs/tasks/), read off one task.Step.
"""

from __future__ import annotations

from typing import Any, NamedTuple

from . import randomize, sensors, task, tasks

Array = Any


class Carry(NamedTuple):
    """What the task keeps from one control step to the next, besides the physics (leading batch dims)."""

    command: Array  # [..., 3] speed [m/s], yaw rate [rad/s], leg height [m]
    pos_ref: Array  # [...] commanded position along the odometry [m]
    yaw_ref: Array  # [...] commanded heading [rad]
    axle_xy: Array  # [..., 2] the axle's world xy at the last step (true travel, for the reward)
    travel_error: Array  # [...] true position error [m]
    last_action: Array  # [..., 4] the action applied, clipped
    # [..., delay_periods, nu] the actuator commands of the last periods, newest first: the delay
    # line a late action waits in (task.delay_index says which one acts at each physics step)
    ctrl_queue: Array
    noise_scale: Array  # [...] the episode's sensor noise level (x obs_noise)
    obs_offset: Array  # [..., OBS_SIZE] the episode's sensor biases, scaled (task.sensor_offset)


class Simulated(NamedTuple):
    """A control step's physics, as a simulator hands it to `step` (leading batch dims)."""

    qpos: Array  # after the step's substeps and events (pushes, command resamples)
    qvel: Array
    down: Array  # [..., 3] unit gravity direction (tilted on a slope)
    action: Array  # [..., 4] what the policy asked for
    ctrl: Array  # [..., nu] its actuator commands (task.action_to_ctrl), which the physics used
    finite: Array  # [...] bool: the physics stayed finite
    noise: Array  # [..., task.OBS_SIZE] a standard normal sample: the observation's sensor noise


class Transition(NamedTuple):
    """One control step's outcome: what the env hands back, and the carry for the next step."""

    carry: Carry
    obs: Array  # [..., task.OBS_SIZE]
    reward: Array  # [...]
    fell: Array  # [...] bool: the body tipped past the fall angle, or the physics blew up
    terms: dict  # reward/<term> -> [...] scaled term


def start(xp, spec: task.TaskSpec, qpos, qvel, down, command, leg, noise, model_u) -> tuple[Carry, Array]:
    """(carry, first observation) of episodes reset to (qpos, qvel) with `command` (its task's sampler's).

    The legs start held where they are: that is the last action the policy sees, and the odometry
    starts at 0 (reset_state), so the commanded position does too. `model_u` is the episode's
    model draw: its sensors' noise level and biases (randomize.sensor_errors).
    """
    reading = task.read(xp, spec, qpos, qvel, down)
    zero = xp.zeros_like(reading.yaw)
    held = (leg - spec.leg_mid) / spec.leg_half + zero
    last_action = xp.stack([zero, zero, held, held], axis=-1)
    ctrl = task.action_to_ctrl(xp, spec, last_action)
    noise_scale, gyro_bias = randomize.sensor_errors(xp, spec.cfg, model_u)
    carry = Carry(
        command=task.first_command(xp, spec, command, leg),
        pos_ref=zero,
        yaw_ref=reading.yaw,
        axle_xy=task.axle_xy(spec, reading, qpos),
        travel_error=zero,
        last_action=last_action,
        ctrl_queue=xp.stack([ctrl] * spec.delay_periods, axis=-2),
        noise_scale=noise_scale + zero,
        obs_offset=task.sensor_offset(xp, spec, gyro_bias + zero[..., None]),
    )
    return carry, task.observe(_held(xp, spec, reading, qpos, qvel, carry), noise)


def step(xp, spec: task.TaskSpec, carry: Carry, sim: Simulated) -> Transition:
    """Everything a control step does after the physics: references, termination, reward, observation.

    Both simulators call this, so MJX and C MuJoCo run one definition of the task; the pushes and
    command resamples draw from each simulator's own random source, so the envs make them.
    """
    qpos, qvel = sim.qpos, sim.qvel
    reading = task.read(xp, spec, qpos, qvel, sim.down)
    pos_ref, yaw_ref = task.references(xp, spec, reading, carry.pos_ref, carry.yaw_ref, carry.command)
    axle, travel_err = task.travel_error(
        xp, spec, reading, qpos, carry.axle_xy, carry.travel_error, carry.command
    )
    after = carry._replace(
        pos_ref=pos_ref,
        yaw_ref=yaw_ref,
        axle_xy=axle,
        travel_error=travel_err,
        last_action=xp.clip(sim.action, -1.0, 1.0),
        ctrl_queue=xp.concatenate([sim.ctrl[..., None, :], carry.ctrl_queue[..., :-1, :]], axis=-2),
    )
    speed = task.ground_speed(xp, spec, reading, qpos, qvel)
    ctx = task.Step(xp, spec, reading, qpos, qvel, after, sim.action, carry.last_action, speed)
    definition = tasks.get(spec.cfg.task)  # its termination and reward terms
    ctx = ctx._replace(fell=definition.terminated(ctx) | ~sim.finite)
    terms, scales = definition.terms(ctx), spec.cfg.reward_scales
    if terms.keys() != scales.keys():  # a task's file names its terms twice: in `terms` and its scales
        named = f"reward terms {sorted(terms)} are not its reward_scales' {sorted(scales)}"
        raise ValueError(f"task {definition.name!r}: {named}")
    scaled = {f"reward/{k}": scales[k] * v for k, v in terms.items()}
    # A blown-up step earns the fall penalty alone (its `fall` scale; none for a task without that
    # term): the other terms are of a state that is not finite.
    reward = xp.where(sim.finite, sum(scaled.values()), -scales.get("fall", 0.0))
    return Transition(after, task.observe(ctx, sim.noise), reward, ctx.fell, scaled)


# The critic's privileged view (MuJoCo Playground's `privileged_state`): the observation without
# noise, what the sensors cannot see (true attitude, speed over the floor, travel), and the
# episode's hidden draws (model randomisation, latency, gravity direction on a slope).
PRIVILEGED_SIZE = task.OBS_SIZE + 4 + randomize.UNIFORMS + 1 + 3


def privileged(xp, spec: task.TaskSpec, carry: Carry, qpos, qvel, down, model_u, latency) -> Array:
    """[..., PRIVILEGED_SIZE] true state for an asymmetric critic; never an input of the policy."""
    reading = task.read(xp, spec, qpos, qvel, down)
    exact = _held(xp, spec, reading, qpos, qvel, carry._replace(obs_offset=xp.zeros_like(carry.obs_offset)))
    clean = task.observe(exact, xp.zeros(qpos.shape[:-1] + (task.OBS_SIZE,)))
    truth = xp.stack([reading.pitch, reading.roll, exact.ground_speed, carry.travel_error], axis=-1)
    late = (latency / max(spec.cfg.latency_substeps_max, 1))[..., None]
    return xp.concatenate([clean, truth, model_u, late, down], axis=-1)


def _held(xp, spec: task.TaskSpec, reading: sensors.Reading, qpos, qvel, carry: Carry) -> task.Step:
    """The step context of a state and its carry outside a step (a reset, the critic's view): the
    carry's last action stands for the step's."""
    speed = task.ground_speed(xp, spec, reading, qpos, qvel)
    return task.Step(xp, spec, reading, qpos, qvel, carry, carry.last_action, carry.last_action, speed)
