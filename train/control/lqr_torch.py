"""The classical controllers as torch modules, checked against control/lqr.py and control/estimator.py:
LQRModule is `lqr-raw` (LQRPolicy.act), FilteredLQRModule is `lqr` (FilteredLQR.step: Kalman
filter, LQR, legs held).

The filter's state goes in and out as a tensor, `(obs, state) -> (action, next_state)`, as
FilteredLQR.step takes it: torch.export captures a pure function of its inputs, so state passed
explicitly works at any batch size, persists wherever the caller keeps it, and resets with torch
alone (`torch.zeros(B, STATE_SIZE)` starts every episode from its measurement). A buffer would fix
the batch size at export time and need a second entry point to reset.
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np
import torch
from torch import nn

from twowheel.train.control.estimator import GATE, RESTART_STEPS, STATE_SIZE


def _field_starts(fields: list[tuple[str, int]]) -> dict[str, int]:
    """Where each observation field (name, size) starts in the vector."""
    sizes = [n for _, n in fields]
    return {name: int(i) for (name, _), i in zip(fields, np.cumsum([0, *sizes[:-1]]))}


class LQRModule(nn.Module):
    """train.lqr.LQRPolicy.act in torch: state estimate, gain interpolated over leg extension, clip.

    The same math in few ops (at batch 1 the time is per op, ~1-3 us each): every quantity the LQR
    reads but pitch = asin(gravity_x) is an affine function of the observation, so one matmul gives
    them all; the gain over the uniform leg grid is a weighted sum of the grid gains with
    train.lqr.grid_weights' hat weights (`hat`); the torques are one more matmul. Bounds are tensors,
    not Python floats (a tensor-scalar op costs ~3 us, a tensor-tensor one ~1 us).
    """

    # columns of the affine map `lin = obs @ P + bias`
    _ERR, _GX, _LEG, _HEIGHT, _DIFF, _LAST, _GY, _GZ = 0, 6, 7, 8, 9, 10, 12, 13

    def __init__(self, policy: Any, fields: list[tuple[str, int]]) -> None:
        super().__init__()
        start = _field_starts(fields)
        sched = policy.schedule
        legs = np.asarray(sched.legs, np.float64)
        if (
            legs.ndim != 1
            or len(legs) < 2
            or legs[1] <= legs[0]
            or not np.allclose(np.diff(legs), legs[1] - legs[0])
        ):
            raise ValueError(
                "lqr: the gain schedule's leg grid must be >= 2 evenly spaced, increasing points"
            )
        gains = np.asarray(sched.gains, np.float64)
        if gains.shape != (len(legs), 2, 6):
            raise ValueError(f"lqr: gains must be [n, 2, 6], got {gains.shape}")
        inv = 1.0 / np.asarray(policy.obs_scale, np.float64)  # raw = obs / scale
        r, half = float(sched.wheel_radius), float(policy.leg_half)
        g, w, ws, lp = start["gravity"], start["gyro"], start["wheel_speed"], start["leg_pos"]
        c, la, pe, he = start["command"], start["last_action"], start["pos_error"], start["heading_error"]
        p, bias = np.zeros((len(inv), 14)), np.zeros(14)
        # error (without pitch) = (pos_error, 0, heading_error, speed - v_cmd, pitch_rate,
        # yaw_rate - yaw_cmd), speed = r * (mean(wheel_speed) + gyro_y)
        p[pe, 0] = inv[pe]
        p[he, 2] = inv[he]
        p[[ws, ws + 1], 3] = 0.5 * r * inv[[ws, ws + 1]]
        p[w + 1, 3] = r * inv[w + 1]
        p[c, 3] = -inv[c]
        p[w + 1, 4] = inv[w + 1]
        p[w + 2, 5] = inv[w + 2]
        p[c + 1, 5] = -inv[c + 1]
        p[g, self._GX] = inv[g]  # gravity x: pitch = asin(clip(., -1, 1))
        p[[lp, lp + 1], self._LEG] = 0.5 * half * inv[[lp, lp + 1]]  # leg extension [m]
        bias[self._LEG] = float(policy.leg_mid)
        # legs: last + clip(clip(height -+ delta / 2) - last, +-leg_rate), delta = last_R - last_L +
        # level_gain * (tan(roll) outside the deadband), tan(roll) = g_y / min(g_z, -0.1) clipped to
        # +-1 (LQRPolicy.act)
        p[c + 2, self._HEIGHT] = inv[c + 2]
        p[la + 3, self._DIFF], p[la + 2, self._DIFF] = 1.0, -1.0  # last_action is read unscaled
        for j in range(2):
            p[la + 2 + j, self._LAST + j] = 1.0
        p[g + 1, self._GY] = inv[g + 1]
        p[g + 2, self._GZ] = inv[g + 2]
        rate = float(policy.leg_rate)
        f32 = functools.partial(torch.as_tensor, dtype=torch.float32)
        self.register_buffer("p", f32(p))
        self.register_buffer("bias", f32(bias))
        self.register_buffer("e_pitch", f32(np.eye(6)[1]))
        self.register_buffer("grid", f32(legs))
        self.register_buffer("inv_step", f32([(len(legs) - 1) / (legs[-1] - legs[0])]))
        self.register_buffer("gains", f32(gains.reshape(len(legs), 12)))  # K [2, 6] row-major per point
        # -K e / torque_limit: sums the products of each row
        self.register_buffer("neg_sum", f32(-np.kron(np.eye(2), np.ones((6, 1))) / sched.torque_limit))
        for name, lo, hi in [
            ("unit", -1.0, 1.0),
            ("leg", legs[0], legs[-1]),
            ("wheel", -policy.max_action, policy.max_action),
            ("rate", -rate, rate),
        ]:
            self.register_buffer(f"{name}_lo", f32([lo]))
            self.register_buffer(f"{name}_hi", f32([hi]))
        self.register_buffer("zero", f32([0.0]))
        self.register_buffer("level", f32([policy.level_gain]))
        self.register_buffer("band_lo", f32([-policy.level_deadband]))
        self.register_buffer("band_hi", f32([policy.level_deadband]))
        self.register_buffer("halves", f32([-0.5, 0.5]))
        self.register_buffer("gz_max", f32([-0.1]))

    def hat(self, leg: torch.Tensor) -> torch.Tensor:
        """train.lqr.grid_weights: [..., n] weights on the leg grid of leg [..., 1], clamped to it."""
        leg = torch.clamp(leg, self.leg_lo, self.leg_hi)
        return torch.clamp(1.0 - torch.abs(leg - self.grid) * self.inv_step, self.zero, self.unit_hi)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        lin = torch.matmul(obs, self.p) + self.bias  # [..., 14]
        pitch = torch.asin(torch.clamp(lin[..., 6:7], self.unit_lo, self.unit_hi))
        return self.control(lin, lin[..., 0:6] + pitch * self.e_pitch, self.zero, self.zero)

    def control(
        self, lin: torch.Tensor, error: torch.Tensor, leg_offset: torch.Tensor, wheel_ff: torch.Tensor
    ) -> torch.Tensor:
        """Actions from `lin` (forward's affine map), the LQR error [..., 6], a leg-height offset and
        a wheel feedforward (action units)."""
        gain = torch.matmul(self.hat(lin[..., 7:8]), self.gains)  # [..., 12] = K(leg)
        torque = torch.matmul(gain * torch.cat([error, error], -1), self.neg_sum)  # -K e / limit
        wheel = torch.clamp(torque + wheel_ff, self.wheel_lo, self.wheel_hi)
        tan_roll = torch.clamp(
            lin[..., 12:13] / torch.minimum(lin[..., 13:14], self.gz_max), self.unit_lo, self.unit_hi
        )
        tan_roll = tan_roll - torch.clamp(tan_roll, self.band_lo, self.band_hi)
        delta = lin[..., 9:10] + self.level * tan_roll
        target = torch.clamp(lin[..., 8:9] + leg_offset + delta * self.halves, self.unit_lo, self.unit_hi)
        last = lin[..., 10:12]
        legs = last + torch.clamp(target - last, self.rate_lo, self.rate_hi)
        return torch.cat([wheel, legs], -1)


class FilteredLQRModule(nn.Module):
    """train.estimator.FilteredLQR.step in torch: (obs [B, OBS], state [B, STATE_SIZE]) -> (action, state)."""

    def __init__(self, policy: Any, fields: list[tuple[str, int]]) -> None:
        super().__init__()
        self.lqr = LQRModule(policy.lqr, fields)
        start = _field_starts(fields)
        inv = 1.0 / np.asarray(policy.lqr.obs_scale, np.float64)
        g, w, ws, pe, he = (
            start[k] for k in ("gravity", "gyro", "wheel_speed", "pos_error", "heading_error")
        )
        c, la = start["command"], start["last_action"]
        # raw measurements y (order estimator.MEASUREMENTS, pitch still as gravity_x), command, last wheels
        cols = [g, w + 1, w + 2, ws, ws + 1, pe, he, c, c + 1]
        pick = np.zeros((len(inv), len(cols) + 2))
        for j, col in enumerate(cols):
            pick[col, j] = inv[col]
        pick[la, len(cols)], pick[la + 1, len(cols) + 1] = 1.0, 1.0  # last_action is read unscaled
        f32 = functools.partial(torch.as_tensor, dtype=torch.float32)
        self.register_buffer("pick", f32(pick))
        self.register_buffer("table", f32(policy.table))
        self.register_buffer("c_t", f32(policy.c.T))
        self.register_buffer("first_t", f32(policy.first.T))
        self.register_buffer("s_inv", f32(policy.s_inv))
        self.register_buffer("limit", f32([policy.lqr.schedule.torque_limit]))
        self.register_buffer("dt", f32([policy.ctrl_dt]))
        self.register_buffer("leash", f32([policy.leash[0], policy.leash[1]]))
        self.register_buffer("leg_offset", f32([policy.leg_offset]))
        # (speed, yaw rate) command -> wheel feedforward in action units
        self.register_buffer("ff_t", f32(np.asarray(policy.feedforward).T / policy.lqr.schedule.torque_limit))
        self.register_buffer("steps", f32(np.arange(RESTART_STEPS + 1)))
        self.gate = float(GATE)
        self.state_size = STATE_SIZE
        self.restart_steps = RESTART_STEPS

    def _wrap(self, angle: torch.Tensor) -> torch.Tensor:
        return torch.remainder(angle + torch.pi, 2 * torch.pi) - torch.pi

    def forward(self, flat: torch.Tensor, state: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        lin = torch.matmul(flat, self.lqr.p) + self.lqr.bias
        m = torch.matmul(flat, self.pick)
        pitch = torch.asin(torch.clamp(m[:, 0:1], -1.0, 1.0))
        y = torch.cat([pitch, m[:, 1:7]], -1)
        t = torch.matmul(self.lqr.hat(lin[:, 7:8]), self.table)
        n = t.shape[0]
        ad, b_now = t[:, :36].reshape(n, 6, 6), t[:, 36:48].reshape(n, 6, 2)
        b_held = t[:, 48:60].reshape(n, 6, 2)
        # the Kalman gain for the number of updates since the (re)start (FilteredLQR.estimate)
        count = state[:, 8]
        pick = (self.steps == (torch.clamp(count, 1.0, self.restart_steps + 1.0) - 1.0)[:, None]).float()
        gains = t[:, 60:].reshape(n, self.restart_steps + 1, 42)
        gain = (pick[:, :, None] * gains).sum(1).reshape(n, 6, 7)
        u_now, u_held = m[:, 9:11] * self.limit, state[:, 6:8] * self.limit
        zero = torch.zeros_like(m[:, 0])
        drift = torch.stack([-m[:, 7], zero, -m[:, 8], zero, zero, zero], -1) * self.dt
        prior = (
            torch.matmul(ad, state[:, :6, None])[:, :, 0] + torch.matmul(b_now, u_now[:, :, None])[:, :, 0]
            + torch.matmul(b_held, u_held[:, :, None])[:, :, 0] + drift
        )  # fmt: skip
        pos = torch.clamp(prior[:, 0:1], -self.leash[0], self.leash[0])
        yaw = torch.clamp(self._wrap(prior[:, 2:3]), -self.leash[1], self.leash[1])
        prior = torch.cat([pos, prior[:, 1:2], yaw, prior[:, 3:]], -1)
        innovation = y - torch.matmul(prior, self.c_t)
        innovation = torch.cat([innovation[:, :6], self._wrap(innovation[:, 6:])], -1)
        post = prior + torch.matmul(gain, innovation[:, :, None])[:, :, 0]
        first = torch.matmul(y, self.first_t)
        s_inv = (pick[:, :, None, None] * self.s_inv).sum(1)
        surprise = (torch.matmul(innovation[:, None, :], s_inv)[:, 0] * innovation).sum(-1)
        fresh = (count <= 0) | (surprise > self.gate)
        z = torch.where(fresh[:, None], first, post)
        count = torch.where(
            fresh, torch.ones_like(count), torch.clamp(count + 1.0, max=self.restart_steps + 1.0)
        )
        cmd = torch.stack([zero, zero, zero, m[:, 7], zero, m[:, 8]], -1)
        action = self.lqr.control(lin, z - cmd, self.leg_offset, torch.matmul(m[:, 7:9], self.ff_t))
        return action, torch.cat([z, m[:, 9:11], count[:, None]], -1)


class InLoopModule(nn.Module):
    """control.in_loop.InLoop with a learned policy: (obs [B, OBS], state [B, STATE_SIZE + policy's])
    -> (action, next state). The filter's state comes first, then the policy's own (a history's)."""

    def __init__(self, lqr: FilteredLQRModule, policy: nn.Module, loop: Any, z_scale: np.ndarray) -> None:
        super().__init__()
        self.lqr, self.policy = lqr, policy
        self.estimate_obs, self.residual_on = bool(loop.estimate_obs), bool(loop.residual_scale)
        self.stateful_policy = hasattr(policy, "state_size")
        self.register_buffer("z_scale", torch.as_tensor(z_scale, dtype=torch.float32))
        self.register_buffer("residual", torch.as_tensor([loop.residual_scale], dtype=torch.float32))

    def forward(self, obs: torch.Tensor, state: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        n = self.lqr.state_size
        lqr, filt = self.lqr(obs, state[:, :n])
        if self.estimate_obs:
            obs = torch.cat([obs, filt[:, : self.z_scale.shape[0]] * self.z_scale], -1)
        if self.stateful_policy:
            action, own = self.policy(obs, state[:, n:])
        else:
            action, own = self.policy(obs), state[:, n:]
        if self.residual_on:
            action = torch.clamp(lqr + self.residual * action, -1.0, 1.0)
        return action, torch.cat([filt, own], -1)
