"""`lqr` in the policy's loop (train.estimate_obs, train.residual_scale): one law on MJX, numpy, torch."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import torch

from twowheel import envs
from twowheel.envs import default_config
from twowheel.envs.gym_env import TwoWheelGymEnv
from twowheel.envs.task import OBS_SIZE
from twowheel.train.agents import brax_ppo
from twowheel.train.config import BraxPPO
from twowheel.train.control.in_loop import ESTIMATE_SIZE, InLoop, LQRInLoop
from twowheel.train.controllers.brax_policy import BraxPolicy
from twowheel.train.controllers.lqr import LQR
from twowheel.train.runs import policy_file

HP = BraxPPO(policy_hidden=(16, 16), value_hidden=(8,), estimate_obs=True, residual_scale=0.3)
STEPS = 150  # 3 s: a tilt caught and settled


def untrained_params(hp: BraxPPO, obs_size: int) -> dict:
    """What brax's PPO starts from: its networks' init, an empty normalizer."""
    nets = brax_ppo._networks(obs_size, 4, hp)
    k_pol, k_val = jax.random.split(jax.random.PRNGKey(0))
    return {
        "normalizer": {
            "mean": np.zeros(obs_size, np.float32),
            "std": np.ones(obs_size, np.float32),
            "summed_variance": np.zeros(obs_size, np.float32),
            "count": np.asarray(0, np.uint64),
            "std_eps": np.asarray(0.0, np.float32),
        },
        "policy": jax.tree.map(np.asarray, nets.policy_network.init(k_pol)),
        "value": jax.tree.map(np.asarray, nets.value_network.init(k_val)),
    }


@pytest.fixture(scope="module")
def residual() -> BraxPolicy:
    cfg = default_config("balance")
    return BraxPolicy("residual", untrained_params(HP, OBS_SIZE + ESTIMATE_SIZE), HP, cfg, step=0)


def c_mujoco_episode(ctrl, seed: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """(obs [T, OBS], actions [T, 4]) of one balance episode from a 12 deg tilt on C MuJoCo."""
    env = TwoWheelGymEnv(default_config("balance"))
    start = np.array([0.8, 0.5, 0.5, 0.5, 0.5, 0.5, 0.0])  # pitch 0.6 of its range forward, at rest
    obs, _ = env.reset(seed=seed, options={"start": start, "command": np.zeros(3)})
    ctrl.reset(1)
    seen, acts = [], []
    for _ in range(STEPS):
        action = np.asarray(ctrl.act(obs[None]))[0]
        seen.append(obs)
        acts.append(action)
        obs, _, term, trunc, _ = env.step(action.astype(np.float32))
        assert not (term or trunc)
    return np.stack(seen), np.stack(acts)


def test_the_untrained_residual_policy_is_lqr(residual):
    """Its output layer starts at zero: action = lqr + 0.3 * tanh(0), the `lqr` controller exactly."""
    obs = np.random.default_rng(0).normal(size=(8, residual.frames * residual.frame_size))
    assert np.all(np.asarray(residual._act(jnp.asarray(obs, jnp.float32))) == 0.0)
    _, ours = c_mujoco_episode(residual)
    _, lqr = c_mujoco_episode(LQR.build(filtered=True))
    np.testing.assert_allclose(ours, lqr, rtol=0, atol=1e-6)


def test_the_filter_in_the_mjx_step_is_the_numpy_one_over_an_episode():
    """LQRInLoop (jax, float32, inside the jitted step) against InLoop on numpy over the same obs."""
    cfg = default_config("balance")
    loop = InLoop.build(cfg, HP)
    env = LQRInLoop(envs.make(cfg), loop)
    reset, step = jax.jit(env.reset), jax.jit(env.step)
    state = reset(jax.random.PRNGKey(2))
    filt = loop.initial_state(np, (1,))
    for _ in range(STEPS):
        raw = np.asarray(state.obs[:OBS_SIZE], np.float64)[None]
        lqr, filt, seen = loop.observe(np, raw, filt)
        np.testing.assert_allclose(np.asarray(state.info["in_loop"]["action"]), lqr[0], rtol=0, atol=1e-5)
        np.testing.assert_allclose(np.asarray(state.obs), seen[0], rtol=0, atol=1e-5)
        state = step(state, jnp.zeros(4, jnp.float32))  # a zero residual: lqr drives
    assert not bool(state.done)


@pytest.mark.parametrize("frames", [1, 3])
def test_the_export_carries_the_filter_and_the_lqr(frames, tmp_path):
    """policy.pt2 of a residual run (with a history too): one program, state in and out, equal to the
    run over an episode."""
    import dataclasses

    from twowheel.train.controllers.export import export
    from twowheel.train.controllers.exported import ExportedPolicy

    hp = dataclasses.replace(HP, obs_history=frames)
    wider = untrained_params(hp, frames * (OBS_SIZE + ESTIMATE_SIZE))
    layer = wider["policy"]["params"]["hidden_2"]
    rng = np.random.default_rng(3)  # a policy that acts: the residual's own share is tested too
    layer["kernel"] = rng.normal(scale=0.3, size=layer["kernel"].shape).astype(np.float32)
    trained = BraxPolicy("trained", wider, hp, default_config("balance"), step=5)
    meta = export(trained, tmp_path / "policy.pt2")
    history = 1 + (frames - 1) * (OBS_SIZE + ESTIMATE_SIZE) if frames > 1 else 0
    assert meta["state_size"] == 9 + history and meta["in_loop"]["residual_scale"] == 0.3
    module, _ = policy_file.load(tmp_path / "policy.pt2")
    obs, want = c_mujoco_episode(trained)
    state = torch.zeros(1, meta["state_size"])
    exported = ExportedPolicy(tmp_path / "policy.pt2")
    exported.reset(1)
    for t in range(STEPS):
        commands, state = module(torch.as_tensor(obs[t : t + 1], dtype=torch.float32), state)
        got = policy_file.commands_to_actions(meta, commands.numpy())[0]
        np.testing.assert_allclose(got, want[t], rtol=0, atol=1e-5)
        np.testing.assert_allclose(exported.act(obs[t : t + 1])[0], want[t], rtol=0, atol=1e-5)
