"""Torch export: parity with Brax PPO (a history policy too), SB3 PPO and the LQR; the file needs nothing but
torch. What the file refuses: tests/test_policy_file.py."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
import torch
from torch_only import run_torch_only

from twowheel.envs import default_config
from twowheel.envs.task import ACTIONS, OBS_FIELDS, OBS_SIZE, TaskSpec, action_to_ctrl, obs_slices
from twowheel.train.controllers import ControllerError
from twowheel.train.controllers.export import export as write
from twowheel.train.runs import policy_file as export

N_OBS = 1000
ATOL = 1e-5  # in action units ([-1, 1])


def to_ctrl(spec: TaskSpec, actions: np.ndarray) -> np.ndarray:
    """envs.task.action_to_ctrl over a batch of actions [..., 4]."""
    return np.asarray(action_to_ctrl(np, spec, np.asarray(actions)))


def check_parity(spec, module, meta, obs: np.ndarray, ref_actions: np.ndarray) -> None:
    """The file's commands match action_to_ctrl of `ref_actions` (clipped as the envs clip), and
    scaled back they are those actions."""
    ref = np.clip(np.asarray(ref_actions, np.float64), -1.0, 1.0)
    with torch.no_grad():
        cmds = module(torch.from_numpy(obs)).numpy()
    acts = export.commands_to_actions(meta, cmds)
    assert acts.shape == cmds.shape == (len(obs), len(ACTIONS))
    assert cmds.dtype == np.float32
    np.testing.assert_allclose(acts, ref, rtol=0, atol=ATOL)
    scale = np.array([spec.torque_limit] * 2 + [spec.leg_half] * 2)
    np.testing.assert_allclose(cmds, to_ctrl(spec, ref), rtol=1e-5, atol=float(ATOL * scale.max()))


def random_obs(rng: np.random.Generator, n: int = N_OBS, spread: float = 1.0) -> np.ndarray:
    return (rng.normal(size=(n, OBS_SIZE)) * spread).astype(np.float32)


def realistic_obs(spec: TaskSpec, rng: np.random.Generator, n: int = N_OBS) -> np.ndarray:
    """Scaled observations a balancing robot sees: gravity near upright, rates and speeds in range."""
    s, u = obs_slices(), rng.uniform
    pitch, roll = u(-0.6, 0.6, n), u(-0.15, 0.15, n)
    g = np.stack([np.sin(pitch), -np.cos(pitch) * np.sin(roll), -np.cos(pitch) * np.cos(roll)], -1)
    g += rng.normal(scale=0.02, size=g.shape)
    raw = np.zeros((n, OBS_SIZE))
    raw[:, s["gravity"]] = g / np.linalg.norm(g, axis=-1, keepdims=True)
    raw[:, s["gyro"]] = u(-3, 3, (n, 3))
    raw[:, s["wheel_speed"]] = u(-40, 40, (n, 2))
    raw[:, s["leg_pos"]] = u(-1.1, 1.1, (n, 1)) + rng.normal(scale=0.05, size=(n, 2))  # past both ends
    raw[:, s["leg_vel"]] = u(-0.5, 0.5, (n, 2))
    raw[:, s["pos_error"]] = u(-1, 1, (n, 1))
    raw[:, s["heading_error"]] = u(-np.pi, np.pi, (n, 1))
    raw[:, s["command"]] = np.stack([u(-1, 1, n), u(-2, 2, n), u(-1.05, 1.05, n)], -1)
    raw[:, s["last_action"]] = u(-1, 1, (n, 4))
    return (raw * spec.obs_scale).astype(np.float32)


# ------------------------------------------------------------------------------------ exports


def random_brax_params(hp, obs_size: int) -> dict:
    """brax-initialised policy params (random biases and normalizer too, wider kernels)."""
    import jax

    from twowheel.train.agents import brax_ppo

    nets = brax_ppo._networks(obs_size, len(ACTIONS), hp)
    k_pol, k_val = jax.random.split(jax.random.PRNGKey(0))
    rng = np.random.default_rng(1)
    policy = jax.tree.map(np.asarray, nets.policy_network.init(k_pol))
    for layer in policy["params"].values():  # wider than init, so tanh saturates on some inputs
        layer["kernel"] = layer["kernel"] * np.float32(1.3)
        layer["bias"] = rng.normal(scale=0.3, size=layer["bias"].shape).astype(np.float32)
    std = rng.uniform(0.2, 3.0, obs_size).astype(np.float32)
    return {
        "normalizer": {
            "mean": rng.normal(scale=0.5, size=obs_size).astype(np.float32),
            "std": std,
            "summed_variance": (std**2 * 1000).astype(np.float32),
            "count": np.asarray(1000, np.uint64),
            "std_eps": np.asarray(0.0, np.float32),
        },
        "policy": policy,
        "value": jax.tree.map(np.asarray, nets.value_network.init(k_val)),
    }


@pytest.fixture(scope="module")
def brax_case(tmp_path_factory):
    """A brax-initialised policy (random biases and normalizer too) as a controller, exported."""
    pytest.importorskip("jax")
    from twowheel.train.config import BraxPPO
    from twowheel.train.controllers.brax_policy import BraxPolicy

    hp = BraxPPO(policy_hidden=(32, 32, 32, 32), value_hidden=(16,))
    params = random_brax_params(hp, OBS_SIZE)
    ctrl = BraxPolicy("brax", params, hp, default_config("balance"), step=1234)
    path = tmp_path_factory.mktemp("brax") / "policy.pt2"
    write(ctrl, path)
    return path, ctrl


@pytest.fixture(scope="module")
def sb3_model():
    pytest.importorskip("stable_baselines3")
    import gymnasium
    from stable_baselines3 import PPO

    from twowheel import envs  # noqa: F401  (registers TwoWheel-*)

    model = PPO("MlpPolicy", gymnasium.make("TwoWheel-Balance-v0"), seed=0, device="cpu")
    with torch.no_grad():  # an untrained action_net is ~0.01 x features: widen it so clipping happens
        model.policy.action_net.weight.normal_(0.0, 1.5)
        model.policy.action_net.bias.uniform_(-0.5, 0.5)
    return model


@pytest.fixture(scope="module")
def sb3_case(sb3_model, tmp_path_factory):
    from twowheel.train.config import SB3PPO
    from twowheel.train.controllers.sb3_policy import SB3Policy

    path = tmp_path_factory.mktemp("sb3") / "policy.pt2"
    write(SB3Policy("sb3", sb3_model, default_config("balance"), SB3PPO()), path)
    return path, sb3_model


# ------------------------------------------------------------------------------------ parity


def test_brax_parity_with_its_jitted_policy(spec, brax_case):
    path, ctrl = brax_case
    module, meta = export.load(path)
    assert meta["kind"] == "brax_ppo" and meta["network"]["hidden"] == [32, 32, 32, 32]
    assert meta["checkpoint_step"] == 1234 and meta["state_size"] == 0
    obs = random_obs(np.random.default_rng(2), spread=2.0)
    ref = ctrl.act(obs)
    assert np.mean(np.abs(ref) > 0.9) > 0.02 and np.mean(np.abs(ref) < 0.5) > 0.2  # tanh's both regimes
    check_parity(spec, module, meta, obs, ref)


def test_sb3_parity_with_predict(spec, sb3_case):
    path, model = sb3_case
    module, meta = export.load(path)
    assert meta["kind"] == "sb3_ppo"
    obs = random_obs(np.random.default_rng(4), spread=2.0)
    ref, _ = model.predict(obs, deterministic=True)
    assert np.mean(np.abs(ref) == 1.0) > 0.05  # predict's clip is exercised
    check_parity(spec, module, meta, obs, ref)


def test_lqr_parity_with_act(spec, lqr_case):
    path, policy = lqr_case
    module, meta = export.load(path)
    assert meta["kind"] == "lqr" and meta["network"]["max_action"] == pytest.approx(policy.max_action)
    obs = realistic_obs(spec, np.random.default_rng(6))
    ref = np.asarray(policy.act(np, obs))
    wheels = np.abs(ref[:, :2])
    assert 0.05 < np.mean(np.isclose(wheels, policy.max_action)) < 0.95  # saturated and linear cases
    check_parity(spec, module, meta, obs, ref)
    # gain-schedule corners: exactly on the grid, below and above it, a batch of one
    s = obs_slices()["leg_pos"]
    for leg in [*policy.schedule.legs, spec.leg_lo - 0.05, spec.leg_hi + 0.05]:
        o = obs[:5].copy()
        o[:, s] = (leg - spec.leg_mid) / spec.leg_half
        check_parity(spec, module, meta, o, policy.act(np, o))
    check_parity(spec, module, meta, obs[:1], policy.act(np, obs[:1]))


# ------------------------------------------------------------------------------------ the file


def test_metadata_travels_inside_and_beside(spec, lqr_case, sb3_case, brax_case):
    for path, kind in [(lqr_case[0], "lqr"), (sb3_case[0], "sb3_ppo"), (brax_case[0], "brax_ppo")]:
        extra = {"meta.json": ""}
        with open(path, "rb") as f:
            torch.export.load(f, extra_files=extra)
        inside = json.loads(extra["meta.json"])
        beside = json.loads(path.with_name(path.name + ".json").read_text())
        assert inside == beside and inside["kind"] == kind
        assert inside["format_version"] == 2 and inside["state_size"] == 0
        assert inside["obs_fields"] == [[n, k] for n, k in OBS_FIELDS]
        np.testing.assert_allclose(inside["obs_scale"], spec.obs_scale)
        assert inside["actions"] == list(ACTIONS) == inside["commands"]
        assert inside["ctrl_dt"] == 0.02
        assert (inside["torque_limit"], inside["leg_mid"], inside["leg_half"]) == pytest.approx(
            (spec.torque_limit, spec.leg_mid, spec.leg_half)
        )
        assert inside["command_units"] == ["N m", "N m", "m", "m"]


def test_commands_to_actions_inverts_the_scaling(spec, meta):
    rng = np.random.default_rng(7)
    acts = rng.uniform(-1, 1, (500, 4)).astype(np.float32)
    back = export.commands_to_actions(meta, to_ctrl(spec, acts))
    assert back.dtype == np.float32 and back.shape == acts.shape
    np.testing.assert_allclose(back, acts, atol=1e-6)
    np.testing.assert_allclose(export.commands_to_actions(meta, to_ctrl(spec, acts[0])), acts[0], atol=1e-6)


def test_exported_lqr_runs_the_gym_env_as_lqr_policy_does(lqr_case):
    """Closing the loop through commands_to_actions: the same episode as with LQRPolicy.act itself."""
    import gymnasium

    from twowheel import envs  # noqa: F401

    module, meta = export.load(lqr_case[0])
    policy = lqr_case[1]
    runs = []
    for exported in (True, False):
        env = gymnasium.make("TwoWheel-Balance-v0")
        obs, _ = env.reset(seed=3)
        trace = [obs]
        for _ in range(100):
            if exported:
                with torch.no_grad():
                    cmd = module(torch.as_tensor(obs, dtype=torch.float32)[None]).numpy()[0]
                action = export.commands_to_actions(meta, cmd)
            else:
                action = np.clip(policy.act(np, np.asarray(obs, np.float32)), -1.0, 1.0)
            obs, _, terminated, truncated, _ = env.step(action)
            trace.append(obs)
            if terminated or truncated:
                break
        env.close()
        runs.append(np.asarray(trace))
    assert runs[0].shape == runs[1].shape
    np.testing.assert_allclose(runs[0], runs[1], atol=1e-3)


def test_exported_files_load_with_torch_alone(spec, lqr_case, sb3_case, brax_case, tmp_path):
    obs = realistic_obs(spec, np.random.default_rng(8), 64)[None]
    paths = [str(lqr_case[0]), str(sb3_case[0]), str(brax_case[0])]
    got = run_torch_only(paths, obs, tmp_path)
    refs = [np.asarray(lqr_case[1].act(np, obs[0])), sb3_case[1].predict(obs[0], deterministic=True)[0]]
    refs.append(brax_case[1].act(obs[0]))
    for path, ref in zip(paths, refs):
        check = export.commands_to_actions(export.load(path)[1], got[path][0])
        np.testing.assert_allclose(check, np.clip(ref, -1, 1), rtol=0, atol=ATOL)


SHIPPED = sorted((Path(__file__).resolve().parents[1] / "checkpoints").glob("shipped-*/policy.pt2"))


def lqr_episodes(steps: int, batch: int) -> np.ndarray:
    """[steps, batch, OBS] float32: C MuJoCo balance episodes under `lqr`, noise and pushes included.

    Independent random observations would be no trajectory for a policy that filters its inputs
    (`lqr` in its loop): its filter would restart on every one.
    """
    from twowheel.envs.cpu_batch import CpuBatch
    from twowheel.train import controllers

    env, ctrl = CpuBatch(default_config("balance"), batch), controllers.load("lqr")
    env.rngs = [np.random.default_rng(i) for i in range(batch)]
    obs, seen = env.reset(range(batch)), []
    ctrl.reset(batch)
    for _ in range(steps):
        seen.append(obs.astype(np.float32))
        obs = env.step(ctrl.act(obs))[0]
    return np.stack(seen)


@pytest.fixture(scope="module")
def whole_episodes() -> np.ndarray:
    """[500, 2, OBS]: two whole 10 s episodes, past the filters' 25-step restart into their steady gain
    (steps 26-499 of each: a fault that acts from the steady state on shows in every one of them)."""
    return lqr_episodes(steps=500, batch=2)


@pytest.fixture(scope="module")
def shipped_commands(whole_episodes, tmp_path_factory) -> dict[str, np.ndarray]:
    """Every shipped file's commands over whole_episodes, from one torch-only process that loads and
    runs each file in turn (a process per file would start torch once per file)."""
    return run_torch_only(SHIPPED, whole_episodes, tmp_path_factory.mktemp("shipped"))


@pytest.mark.parametrize("policy", SHIPPED, ids=[p.parent.name for p in SHIPPED])
def test_shipped_policy_loads_with_torch_alone_and_matches_its_run(
    spec, policy, whole_episodes, shipped_commands, tmp_path
):
    from twowheel.train import controllers

    obs = whole_episodes  # [T, B, OBS]: what a policy with a filter or history follows
    commands = shipped_commands[str(policy)]
    run = controllers.load(str(policy.parent))
    meta = export.load(policy)[1]
    assert meta["kind"] == run.kind and meta["checkpoint_step"] == run.step
    run.reset(obs.shape[1])
    ref = np.stack([run.act(o) for o in obs])  # a history policy's frames: its state in the file
    got = export.commands_to_actions(meta, commands)
    np.testing.assert_allclose(got, np.clip(ref, -1, 1), rtol=0, atol=ATOL)
    write(run, tmp_path / "again.pt2")  # re-exported today: the same metadata, byte for byte
    assert (tmp_path / "again.pt2.json").read_bytes() == policy.with_name("policy.pt2.json").read_bytes()


@pytest.fixture(scope="module")
def history_run(tmp_path_factory):
    """A brax_ppo run directory whose policy reads its last 3 observations (random params), exported."""
    pytest.importorskip("jax")
    import pickle

    from twowheel.train import controllers
    from twowheel.train.config import load_config
    from twowheel.train.runs.run_dir import RunDir, checkpoint_meta

    overrides = ["train.obs_history=3", "train.policy_hidden=[32,32]"]
    cfg = load_config(Path(__file__).resolve().parents[1] / "configs/balance_quick.yaml", overrides)
    path = tmp_path_factory.mktemp("history") / "run"
    run = RunDir.create(path, cfg)
    run.save_checkpoint(777, pickle.dumps(random_brax_params(cfg.train, 3 * OBS_SIZE)), checkpoint_meta(cfg))
    ctrl = controllers.load(str(path))
    write(ctrl, run.policy_path)
    with pytest.raises(ControllerError, match="reads 63 inputs, not obs_history=1 x 21"):
        type(ctrl)("run", ctrl.params, dataclasses.replace(ctrl.hp, obs_history=1), ctrl.env)
    return run.policy_path, ctrl


def test_history_policy_export_matches_its_run_over_whole_episodes(history_run, tmp_path):
    """The run's policy with its history (kept per episode by BraxPolicy) on the tilt sweep in C MuJoCo
    and MJX, and the exported file on the same observations, its history as its state, torch alone."""
    from twowheel.train.agents import brax_ppo
    from twowheel.train.eval.rollout import run_suite
    from twowheel.train.eval.scenarios import suite

    path, ctrl = history_run
    meta = export.load(path)[1]
    assert meta["obs_history"] == 3 and meta["state_size"] == 1 + 2 * OBS_SIZE
    assert meta["checkpoint_step"] == 777 and meta["kind"] == "brax_ppo"
    tilt = [s for s in suite("balance", 1) if s.kind == "tilt"]  # 9 episodes of 250 steps
    seen: dict[str, list] = {"mujoco": [], "mjx": []}
    for sim, steps in seen.items():

        def act(obs, steps=steps):
            action = ctrl.act(obs)
            steps.append((obs.copy(), action))
            return action

        run_suite(tilt, act, sim, seed=0, reset=ctrl.reset)
    obs = np.concatenate([np.stack([o for o, _ in steps]) for steps in seen.values()], 1)  # [T, 18, OBS]
    ref = np.concatenate([np.stack([a for _, a in steps]) for steps in seen.values()], 1)
    got = export.commands_to_actions(meta, run_torch_only([path], obs, tmp_path)[str(path)])
    np.testing.assert_allclose(got, np.clip(ref, -1, 1), rtol=0, atol=ATOL)
    # the history matters: the same policy on three copies of each observation acts otherwise
    flat = brax_ppo.make_inference_fn(3 * OBS_SIZE, len(ACTIONS), ctrl.hp, ctrl.params)
    alone = np.stack([np.asarray(flat(np.tile(o, 3))) for o in obs])
    assert np.abs(alone - ref).max() > 0.05
