"""A classical law in the policy's loop (train.estimate_obs, train.residual_scale, train.in_loop_law):
one law on MJX, numpy, torch, for brax PPO and SB3; `lqr-planar` and `lqr` alike."""

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import torch

from twowheel import envs
from twowheel.envs import default_config
from twowheel.envs.gym_env import TwoWheelGymEnv
from twowheel.envs.task import OBS_SIZE
from twowheel.train.agents import brax_ppo, sb3_ppo
from twowheel.train.agents.brax_in_loop import LQRInLoop
from twowheel.train.agents.stack import PolicyStack
from twowheel.train.config import IN_LOOP_LAWS, SB3PPO, BraxPPO
from twowheel.train.controllers.brax_policy import BraxPolicy
from twowheel.train.controllers.export import export
from twowheel.train.controllers.exported import ExportedPolicy
from twowheel.train.controllers.lqr import LQR
from twowheel.train.controllers.sb3_policy import SB3Policy
from twowheel.train.laws import estimator, full_lqr, kalman
from twowheel.train.laws.by_name import LAWS
from twowheel.train.laws.in_loop import ESTIMATE_SIZE, InLoop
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


@pytest.fixture(scope="module", params=IN_LOOP_LAWS)
def law(request) -> str:
    return request.param


@pytest.fixture(scope="module")
def residual(law) -> BraxPolicy:
    hp = dataclasses.replace(HP, in_loop_law=law)
    params = untrained_params(hp, OBS_SIZE + ESTIMATE_SIZE)
    return BraxPolicy("residual", params, hp, default_config("balance"), step=0)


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


@functools.cache
def law_episode(name: str) -> np.ndarray:
    """The classical controller `name`'s actions [T, 4] on c_mujoco_episode (once per law)."""
    return c_mujoco_episode(LQR.build(name))[1]


@pytest.fixture(scope="module")
def lqr_episode(law) -> np.ndarray:
    return law_episode(law)


def test_the_config_names_the_filtered_laws():
    """config.py keeps its own list (it imports nothing heavy): the laws with a filter state."""
    assert {n for n, law in LAWS.items() if hasattr(law, "state_size")} == set(IN_LOOP_LAWS)


def test_the_untrained_residual_policy_is_lqr(residual, lqr_episode):
    """Its output layer starts at zero: action = lqr + 0.3 * tanh(0), the classical controller exactly."""
    obs = np.random.default_rng(0).normal(size=(8, residual.stack.input_size))
    assert np.all(np.asarray(residual._act(jnp.asarray(obs, jnp.float32))) == 0.0)
    np.testing.assert_allclose(c_mujoco_episode(residual)[1], lqr_episode, rtol=0, atol=1e-6)


@pytest.mark.parametrize("name", IN_LOOP_LAWS)
def test_the_filter_in_the_mjx_step_is_the_numpy_one_over_an_episode(name):
    """LQRInLoop (jax, float32, inside the jitted step) against InLoop on numpy over the same obs."""
    cfg = default_config("balance")
    loop = InLoop.build(cfg, dataclasses.replace(HP, in_loop_law=name))
    assert loop.name == name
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


def assert_export_matches(ctrl, path) -> dict:
    """Export `ctrl`: its torch program (state passed along) and ExportedPolicy equal to it over a
    C MuJoCo episode within 1e-5. Returns the metadata."""
    meta = export(ctrl, path)
    module, _ = policy_file.load(path)
    obs, want = c_mujoco_episode(ctrl)
    state = torch.zeros(1, meta["state_size"])
    exported = ExportedPolicy(path)
    exported.reset(1)
    for t in range(STEPS):
        commands, state = module(torch.as_tensor(obs[t : t + 1], dtype=torch.float32), state)
        got = policy_file.commands_to_actions(meta, commands.numpy())[0]
        np.testing.assert_allclose(got, want[t], rtol=0, atol=1e-5)
        np.testing.assert_allclose(exported.act(obs[t : t + 1])[0], want[t], rtol=0, atol=1e-5)
    return meta


def test_the_export_carries_the_filter_and_the_lqr(tmp_path):
    """policy.pt2 of a residual run on `lqr` with a history: one program, state [filter | history]
    in and out, equal to the run over an episode (the SB3 test below has one on `lqr-planar`
    without a history)."""
    frames = 3
    hp = dataclasses.replace(HP, obs_history=frames, in_loop_law="lqr")
    wider = untrained_params(hp, frames * (OBS_SIZE + ESTIMATE_SIZE))
    layer = wider["policy"]["params"]["hidden_2"]
    rng = np.random.default_rng(3)  # a policy that acts: the residual's own share is tested too
    layer["kernel"] = rng.normal(scale=0.3, size=layer["kernel"].shape).astype(np.float32)
    trained = BraxPolicy("trained", wider, hp, default_config("balance"), step=5)
    meta = assert_export_matches(trained, tmp_path / "policy.pt2")
    history = 1 + (frames - 1) * (OBS_SIZE + ESTIMATE_SIZE)
    assert meta["state_size"] == full_lqr.STATE_SIZE + history and meta["in_loop"]["law"] == "lqr"


def test_sb3_residual_is_lqr_untrained_trains_and_exports(tmp_path):
    """SB3 PPO with both keys: untrained (action_net at zero) it is `lqr-planar`; it trains on
    InLoopVecEnv; its export (filter, lqr and the MLP, no history) equals it over an episode."""
    cfg = default_config("balance")
    lqr_episode = law_episode("lqr-planar")
    hp = SB3PPO(n_envs=4, n_steps=32, batch_size=64, n_epochs=2, net_arch=(16, 16), total_timesteps=128)
    hp = dataclasses.replace(hp, estimate_obs=True, residual_scale=0.3)
    venv = sb3_ppo.make_vec_env(cfg, hp.n_envs, PolicyStack.build(cfg, hp))
    assert venv.observation_space.shape == (OBS_SIZE + ESTIMATE_SIZE,)
    untrained = SB3Policy("untrained", sb3_ppo.new_model(venv, hp, seed=0), cfg, hp)
    np.testing.assert_allclose(c_mujoco_episode(untrained)[1], lqr_episode, rtol=0, atol=1e-6)
    model = sb3_ppo.train(cfg, hp, seed=0, checkpoint_every=128, checkpoint_cb=None, progress_cb=None).model
    with torch.no_grad():  # a policy that acts, as above
        model.policy.action_net.bias.uniform_(-0.5, 0.5)
    meta = assert_export_matches(SB3Policy("trained", model, cfg, hp, step=128), tmp_path / "policy.pt2")
    assert meta["state_size"] == estimator.STATE_SIZE and meta["kind"] == "sb3_ppo"


def test_sb3_env_restarts_the_filter_with_each_episode():
    """InLoopVecEnv: an ended episode's terminal observation continues its filter; the next
    episode's first observation starts a fresh one (one update since the restart)."""
    still = dict(init_pitch_deg=0.0, init_pitch_rate=0.0, init_speed=0.0, init_yaw_rate=0.0)  # no gate
    cfg = dataclasses.replace(default_config("balance"), episode_s=0.1, **still)  # 5 steps an episode
    hp = SB3PPO(estimate_obs=True, residual_scale=0.3)  # zero actions: `lqr` drives
    venv = sb3_ppo.make_vec_env(cfg, 2, PolicyStack.build(cfg, hp))
    venv.seed(0)  # unseeded, the innovation gate restarts 5-8% of filters early (docs/experiments.md E135)
    venv.reset()
    looped = venv.venv.looped
    for _ in range(5):
        before = looped.state.copy()
        obs, _, dones, infos = venv.step(np.zeros((2, 4), np.float32))
    assert dones.all() and obs.shape == (2, OBS_SIZE + ESTIMATE_SIZE)
    count, first = estimator.STATE_SIZE - 1, kalman.STEADY + 1  # an episode's first update
    np.testing.assert_array_equal(looped.state[:, count], first)  # restarted from that observation
    for i in range(2):
        last = infos[i]["terminal_observation"]
        _, after, seen = looped.loop.observe(np, last[None, :OBS_SIZE].astype(np.float64), before[i : i + 1])
        assert last.shape == (OBS_SIZE + ESTIMATE_SIZE,) and after[0, count] == first + 5  # its 6th update
        np.testing.assert_allclose(last, seen[0], atol=1e-6)
