"""Reward terms a task picks from: each maps a step (task.Step) to an unscaled term [...].

A task's `terms(ctx)` returns {name: term}, these or its own; its config's `reward_scales` weigh
them by name, and each carries its own sign (a penalty is <= 0). Tracking terms are
task.closeness of an error, 1 on target; speed and position read the axle's true motion
(task.ground_speed, task.travel_error), never the encoders: a policy rewarded on odometry rides one
wheel and spins the other backwards while it rolls away (docs/experiments.md, "odometry reward").
"""

from __future__ import annotations

from typing import Any

from . import sensors
from .task import Step, closeness, leg_height

Array = Any


def alive(ctx: Step) -> Array:
    """1 every step the episode goes on."""
    return ctx.xp.ones_like(ctx.reading.pitch)


def speed(ctx: Step) -> Array:
    """Forward speed over the floor against the commanded one, over tracking_width[0]."""
    error = ctx.ground_speed - ctx.carry.command[..., 0]
    return closeness(ctx.xp, error, ctx.spec.cfg.tracking_width[0])


def yaw_rate(ctx: Step) -> Array:
    """Yaw rate against the commanded one, over tracking_width[1]."""
    error = ctx.qvel[..., 5] - ctx.carry.command[..., 1]
    return closeness(ctx.xp, error, ctx.spec.cfg.tracking_width[1])


def position(ctx: Step) -> Array:
    """The true travel error (on the reference leash), over position_width."""
    return closeness(ctx.xp, ctx.carry.travel_error, ctx.spec.cfg.position_width)


def heading(ctx: Step) -> Array:
    """The heading against the commanded one, over 0.2 rad."""
    error = sensors.wrap_angle(ctx.xp, ctx.reading.yaw - ctx.carry.yaw_ref)
    return closeness(ctx.xp, error, 0.2)


def height(ctx: Step) -> Array:
    """The legs' position against the commanded height, over 2 cm."""
    return closeness(ctx.xp, leg_height(ctx) - ctx.carry.command[..., 2], 0.02)


def pitch(ctx: Step) -> Array:
    """-pitch^2 [rad^2]."""
    return -(ctx.reading.pitch**2)


def pitch_rate(ctx: Step) -> Array:
    """-(pitch rate)^2 [rad^2/s^2]."""
    return -(ctx.qvel[..., 4] ** 2)


def roll(ctx: Step) -> Array:
    """-roll^2 [rad^2]."""
    return -(ctx.reading.roll**2)


def slip(ctx: Step) -> Array:
    """-(encoder speed - true speed)^2: wheels slipping or spun in the air, which the odometry counts
    as progress (a drive policy bought position reward so)."""
    return -((ctx.reading.speed - ctx.ground_speed) ** 2)


def torque(ctx: Step) -> Array:
    """-0.5 * sum of the wheel actions squared: their mean (.mean costs numpy twice the sum)."""
    return -0.5 * (ctx.action[..., :2] ** 2).sum(axis=-1)


def action_rate(ctx: Step) -> Array:
    """-0.25 * sum of the action's change since the step before, squared: its mean."""
    return -0.25 * ((ctx.action - ctx.previous_action) ** 2).sum(axis=-1)


def fall(ctx: Step) -> Array:
    """-1 on the step the episode ends (the task's termination, or a blown-up physics)."""
    return -ctx.xp.asarray(ctx.fell, dtype=ctx.reading.pitch.dtype)
