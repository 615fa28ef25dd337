"""Torch export: parity with Brax PPO, SB3 PPO and the LQR; the file needs nothing but torch."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import numpy as np
import pytest
import torch

from twowheel.envs.robot import load_model
from twowheel.envs.task import ACTIONS, OBS_FIELDS, OBS_SIZE, TaskSpec, action_to_ctrl, obs_slices
from twowheel.envs.tasks.common import base_config
from twowheel.train import export

N_OBS = 1000
ATOL = 1e-5  # in action units ([-1, 1])


@pytest.fixture(scope="module")
def spec() -> TaskSpec:
    return TaskSpec.build(base_config(), load_model())


@pytest.fixture(scope="module")
def meta(spec) -> dict:
    return export.make_meta(spec, ctrl_dt=base_config()["ctrl_dt"])


def to_ctrl(spec: TaskSpec, actions: np.ndarray) -> np.ndarray:
    """envs.task.action_to_ctrl over a batch of actions [..., 4]."""
    return np.asarray(action_to_ctrl(np, spec, np.asarray(actions)))


def check_parity(spec, module, obs: np.ndarray, ref_actions: np.ndarray) -> None:
    """Exported actions match `ref_actions` (clipped as the envs clip) and commands match action_to_ctrl."""
    ref = np.clip(np.asarray(ref_actions, np.float64), -1.0, 1.0)
    x = torch.from_numpy(obs)
    with torch.no_grad():
        acts, cmds = module.actions(x).numpy(), module(x).numpy()
    assert acts.shape == cmds.shape == (len(obs), len(ACTIONS))
    assert acts.dtype == cmds.dtype == np.float32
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


@pytest.fixture(scope="module")
def brax_case(spec, tmp_path_factory):
    """A brax-initialised policy (random biases and normalizer too), exported, and brax's own act."""
    jax = pytest.importorskip("jax")
    from twowheel.train import brax_ppo

    hp = brax_ppo.PPOConfig(policy_hidden=(32, 32, 32, 32), value_hidden=(16,))
    nets = brax_ppo._networks(OBS_SIZE, len(ACTIONS), hp)
    k_pol, k_val = jax.random.split(jax.random.PRNGKey(0))
    rng = np.random.default_rng(1)
    policy = jax.tree.map(np.asarray, nets.policy_network.init(k_pol))
    for layer in policy["params"].values():  # wider than init, so tanh saturates on some inputs
        layer["kernel"] = layer["kernel"] * np.float32(1.3)
        layer["bias"] = rng.normal(scale=0.3, size=layer["bias"].shape).astype(np.float32)
    std = rng.uniform(0.2, 3.0, OBS_SIZE).astype(np.float32)
    params = {
        "normalizer": {
            "mean": rng.normal(scale=0.5, size=OBS_SIZE).astype(np.float32),
            "std": std,
            "summed_variance": (std**2 * 1000).astype(np.float32),
            "count": np.asarray(1000, np.uint64),
            "std_eps": np.asarray(0.0, np.float32),
        },
        "policy": policy,
        "value": jax.tree.map(np.asarray, nets.value_network.init(k_val)),
    }
    path = tmp_path_factory.mktemp("brax") / "policy.pt"
    export.export_controller("brax", params, path, ctrl_dt=0.02, spec=spec, hp=hp)
    act = brax_ppo.make_inference_fn(OBS_SIZE, len(ACTIONS), hp, params)
    return path, params, act, brax_ppo.policy_to_numpy(params)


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
def sb3_case(spec, sb3_model, tmp_path_factory):
    path = tmp_path_factory.mktemp("sb3") / "policy.pt"
    export.export_controller("sb3", sb3_model, path, ctrl_dt=0.02, spec=spec)
    return path, sb3_model


@pytest.fixture(scope="module")
def lqr_case(spec, tmp_path_factory):
    from twowheel.train.lqr import LQRPolicy

    policy = LQRPolicy.build(load_model(), base_config()["ctrl_dt"])
    path = tmp_path_factory.mktemp("lqr") / "lqr.pt"
    export.export_controller("lqr", policy, path, ctrl_dt=base_config()["ctrl_dt"], spec=spec)
    return path, policy


# ------------------------------------------------------------------------------------ parity


def test_brax_parity_with_make_inference_fn(spec, brax_case):
    path, _, act, desc = brax_case
    module, meta = export.load_exported(path)
    assert meta["kind"] == "brax_ppo" and meta["network"]["hidden"] == [32, 32, 32, 32]
    obs = random_obs(np.random.default_rng(2), spread=2.0)
    ref = np.asarray(act(obs))
    assert np.mean(np.abs(ref) > 0.9) > 0.02 and np.mean(np.abs(ref) < 0.5) > 0.2  # tanh's both regimes
    check_parity(spec, module, obs, ref)
    from twowheel.train.brax_ppo import numpy_policy

    np.testing.assert_allclose(
        module.actions(torch.from_numpy(obs)).numpy(), numpy_policy(desc, obs), atol=ATOL
    )


def test_brax_export_from_description_and_hidden_check(spec, meta, brax_case, tmp_path):
    from twowheel.train import brax_ppo

    _, params, act, desc = brax_case
    export.export_brax(desc, None, tmp_path / "d.pt", meta)  # a policy_to_numpy description needs no hp
    module, _ = export.load_exported(tmp_path / "d.pt")
    obs = random_obs(np.random.default_rng(3))
    check_parity(spec, module, obs, np.asarray(act(obs)))
    with pytest.raises(export.ExportError, match="hidden"):
        export.export_brax(params, brax_ppo.PPOConfig(policy_hidden=(64, 64)), tmp_path / "h.pt", meta)
    assert not (tmp_path / "h.pt").exists() and not (tmp_path / "h.pt.json").exists()


def test_sb3_parity_with_predict(spec, sb3_case):
    path, model = sb3_case
    module, meta = export.load_exported(path)
    assert meta["kind"] == "sb3_ppo"
    obs = random_obs(np.random.default_rng(4), spread=2.0)
    ref, _ = model.predict(obs, deterministic=True)
    assert np.mean(np.abs(ref) == 1.0) > 0.05  # predict's clip is exercised
    check_parity(spec, module, obs, ref)


def test_sb3_parity_behind_vec_normalize(spec, meta, sb3_model, tmp_path):
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from twowheel import envs  # noqa: F401

    vec = VecNormalize(
        DummyVecEnv([lambda: __import__("gymnasium").make("TwoWheel-Balance-v0")]), clip_obs=3.0
    )
    rng = np.random.default_rng(5)
    vec.obs_rms.mean = rng.normal(size=OBS_SIZE)
    vec.obs_rms.var = rng.uniform(0.1, 4.0, OBS_SIZE)
    export.export_sb3(sb3_model, tmp_path / "n.pt", meta, vec_normalize=vec)
    module, got = export.load_exported(tmp_path / "n.pt")
    assert got["network"]["vec_normalize"] is True
    obs = random_obs(rng, spread=3.0)
    ref, _ = sb3_model.predict(vec.normalize_obs(obs).astype(np.float32), deterministic=True)
    check_parity(spec, module, obs, ref)


def test_lqr_parity_with_act(spec, lqr_case):
    path, policy = lqr_case
    module, meta = export.load_exported(path)
    assert meta["kind"] == "lqr" and meta["network"]["max_action"] == pytest.approx(policy.max_action)
    obs = realistic_obs(spec, np.random.default_rng(6))
    ref = np.asarray(policy.act(np, obs))
    wheels = np.abs(ref[:, :2])
    assert 0.05 < np.mean(np.isclose(wheels, policy.max_action)) < 0.95  # saturated and linear cases
    check_parity(spec, module, obs, ref)
    # gain-schedule corners: exactly on the grid, below and above it, single observations
    s = obs_slices()["leg_pos"]
    for leg in [*policy.schedule.legs, spec.leg_lo - 0.05, spec.leg_hi + 0.05]:
        o = obs[:5].copy()
        o[:, s] = (leg - spec.leg_mid) / spec.leg_half
        check_parity(spec, module, o, policy.act(np, o))
    one = torch.from_numpy(obs[0])
    assert module(one).shape == (4,)
    np.testing.assert_allclose(module(one).numpy(), module(one[None])[0].numpy())


# ------------------------------------------------------------------------------------ the file


def test_metadata_travels_inside_and_beside(spec, lqr_case, sb3_case, brax_case):
    for path, kind in [(lqr_case[0], "lqr"), (sb3_case[0], "sb3_ppo"), (brax_case[0], "brax_ppo")]:
        extra = {"meta.json": ""}
        module = torch.jit.load(str(path), _extra_files=extra)
        inside = json.loads(extra["meta.json"])
        beside = json.loads(path.with_name(path.name + ".json").read_text())
        assert inside == beside == json.loads(module.metadata())
        assert inside["kind"] == module.kind == kind
        assert inside["obs_fields"] == [[n, k] for n, k in OBS_FIELDS]
        assert module.obs_names == [n for n, _ in OBS_FIELDS] and module.obs_sizes == [
            k for _, k in OBS_FIELDS
        ]
        np.testing.assert_allclose(module.obs_scale, spec.obs_scale)
        assert inside["actions"] == module.action_names == list(ACTIONS) == inside["commands"]
        assert inside["ctrl_dt"] == module.ctrl_dt == 0.02
        assert (module.torque_limit, module.leg_mid, module.leg_half) == pytest.approx(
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

    module, meta = export.load_exported(lqr_case[0])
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


BLOCKED = (
    "jax",
    "jaxlib",
    "brax",
    "flax",
    "optax",
    "stable_baselines3",
    "mujoco",
    "gymnasium",
    "scipy",
    "numpy",  # torch runs without it: the file must too
    "twowheel",
)

TORCH_ONLY = textwrap.dedent(
    """
    import sys
    BLOCKED = {blocked!r}
    for name in BLOCKED:
        sys.modules[name] = None  # `import name` now raises ImportError

    class Block:
        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] in BLOCKED:
                raise ImportError("blocked: " + name)
            return None

    sys.meta_path.insert(0, Block())
    for name in BLOCKED:
        try:
            __import__(name)
        except ImportError:
            pass
        else:
            raise SystemExit("guard failed for " + name)

    import json
    import torch

    path, obs_path, out_path = sys.argv[1:4]
    extra = {{"meta.json": ""}}
    m = torch.jit.load(path, _extra_files=extra)
    meta = json.loads(extra["meta.json"])
    assert meta == json.loads(open(path + ".json").read()) == json.loads(m.metadata())
    obs = torch.load(obs_path)
    assert obs.shape[-1] == meta["obs_size"] == m.obs_size == 21
    with torch.no_grad():
        out = {{"commands": m(obs), "actions": m.actions(obs)}}
    torch.save(out, out_path)
    leaked = [n for n in BLOCKED if sys.modules.get(n) is not None]
    assert not leaked, leaked
    print(meta["kind"], m.kind, meta["ctrl_dt"], out["commands"].shape)
    """
)


def test_exported_files_load_with_torch_alone(spec, lqr_case, sb3_case, brax_case, tmp_path):
    script = tmp_path / "torch_only.py"
    script.write_text(TORCH_ONLY.format(blocked=BLOCKED))
    obs = torch.from_numpy(realistic_obs(spec, np.random.default_rng(8), 64))
    torch.save(obs, tmp_path / "obs.pt")
    for path, kind in [(lqr_case[0], "lqr"), (sb3_case[0], "sb3_ppo"), (brax_case[0], "brax_ppo")]:
        out_path = tmp_path / f"{kind}.out.pt"
        # -I: no PYTHONPATH, no cwd on sys.path, so the repo's packages are out of reach too
        proc = subprocess.run(
            [sys.executable, "-I", str(script), str(path), str(tmp_path / "obs.pt"), str(out_path)],
            cwd=tmp_path,
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert proc.returncode == 0, proc.stderr[-3000:]
        assert proc.stdout.split()[:3] == [kind, kind, "0.02"]
        got = torch.load(out_path)
        module, _ = export.load_exported(path)
        with torch.no_grad():
            assert torch.equal(got["commands"], module(obs)) and torch.equal(
                got["actions"], module.actions(obs)
            )


# ------------------------------------------------------------------------------------ rejects


def _one_line(err: pytest.ExceptionInfo) -> str:
    msg = str(err.value)
    assert msg and "\n" not in msg
    return msg


def test_load_exported_rejects_what_is_not_a_policy(meta, brax_case, tmp_path):
    with pytest.raises(export.ExportError, match="no such file") as err:
        export.load_exported(tmp_path / "missing.pt")
    _one_line(err)

    (tmp_path / "text.pt").write_text("not a model\n")
    with pytest.raises(export.ExportError, match="not a TorchScript file") as err:
        export.load_exported(tmp_path / "text.pt")
    _one_line(err)

    torch.save({"weights": torch.zeros(3)}, tmp_path / "pickle.pt")  # torch.save, not TorchScript
    with pytest.raises(export.ExportError, match="not a TorchScript file") as err:
        export.load_exported(tmp_path / "pickle.pt")
    _one_line(err)

    torch.jit.save(torch.jit.script(torch.nn.Linear(21, 4)), str(tmp_path / "bare.pt"))  # no metadata
    with pytest.raises(export.ExportError, match="without twowheel metadata") as err:
        export.load_exported(tmp_path / "bare.pt")
    _one_line(err)

    other = {"format": "something-else"}
    torch.jit.save(
        torch.jit.script(torch.nn.Linear(21, 4)), str(tmp_path / "other.pt"), {"meta.json": json.dumps(other)}
    )
    with pytest.raises(export.ExportError, match="not a twowheel policy") as err:
        export.load_exported(tmp_path / "other.pt")
    _one_line(err)

    # a self-consistent policy on a different observation layout: 22 inputs
    desc = dict(brax_case[3])
    k0 = desc["layers"][0]["kernel"]
    desc["layers"] = [
        {"kernel": np.vstack([k0, k0[:1]]), "bias": desc["layers"][0]["bias"]},
        *desc["layers"][1:],
    ]
    desc["obs_mean"], desc["obs_std"] = np.zeros(22, np.float32), np.ones(22, np.float32)
    wide = {**meta, "kind": "brax_ppo", "obs_fields": [*meta["obs_fields"], ["extra", 1]], "obs_size": 22}
    wide["obs_scale"] = [*meta["obs_scale"], 1.0]
    with pytest.raises(export.ExportError, match="observations") as err:  # our export checks its own file
        export.export_brax(desc, None, tmp_path / "wide.pt", wide)
    assert ".tmp" not in _one_line(err) and "wide.pt" in str(err.value)
    assert not list(tmp_path.glob("wide.pt*")) and not list(tmp_path.glob(".wide*"))
    module = export.ExportedPolicy(
        export.BraxMLP(desc["obs_mean"], desc["obs_std"], torch.nn.Linear(22, 4)), wide
    )
    torch.jit.save(torch.jit.script(module), str(tmp_path / "wide.pt"), {"meta.json": json.dumps(wide)})
    with pytest.raises(export.ExportError, match="policy takes 22 observations .* task gives 21") as err:
        export.load_exported(tmp_path / "wide.pt")
    _one_line(err)
    assert export.load_exported(tmp_path / "wide.pt", check_task=False)[1]["obs_size"] == 22


def test_export_rejects_bad_input_and_writes_nothing(spec, meta, sb3_model, tmp_path):
    with pytest.raises(export.ExportError, match="unknown controller kind"):
        export.export_controller("dqn", object(), tmp_path / "p.pt", ctrl_dt=0.02, spec=spec)
    with pytest.raises(export.ExportError, match="ctrl_dt"):
        export.export_controller("sb3", sb3_model, tmp_path / "p.pt", ctrl_dt=0.0, spec=spec)
    with pytest.raises(export.ExportError, match="obs_size"):
        export.export_sb3(sb3_model, tmp_path / "p.pt", {**meta, "obs_size": 20})
    assert list(tmp_path.iterdir()) == []
    export.export_sb3(sb3_model, tmp_path / "ok.pt", meta)
    module, _ = export.load_exported(tmp_path / "ok.pt")
    with pytest.raises(Exception, match=r"expected observations \[\.\.\., 21\]"):
        module(torch.zeros(2, 20))
