"""train/config/__init__.py: YAML -> typed config; every bad key or value is one line naming file and key."""

import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from twowheel import envs
from twowheel.train import config as C
from twowheel.train.config import SB3PPO, BraxPPO, Config, ConfigError, dump_config, load_config

CONFIGS = sorted((Path(__file__).parent.parent / "configs").glob("*.yaml"))
BALANCE = envs.default_config("balance")
BRAX = "task: balance\nalgo: brax_ppo\n"
SB3 = "task: balance\nalgo: sb3_ppo\n"


@pytest.fixture
def write(tmp_path):
    def write(text, name="cfg.yaml"):
        path = tmp_path / name
        path.write_text(textwrap.dedent(text))
        return path

    return write


def error(path, overrides=()):
    with pytest.raises(ConfigError) as e:
        load_config(path, overrides)
    message = str(e.value)
    assert "\n" not in message, message
    return message


BAD_FILES = [
    # (file text, substrings the one-line message must hold)
    (BRAX + "train: {num_env: 256}", ["train.num_env", "unknown key", "did you mean train.num_envs?"]),
    (BRAX + "sed: 3", ["sed", "did you mean seed?"]),
    (BRAX + "num_envs: 256", ["num_envs", "did you mean train.num_envs?"]),
    (SB3 + "train: {num_envs: 8}", ["train.num_envs", "sb3_ppo", "did you mean train.n_envs?"]),
    (BRAX + "train: {num_envs: -4}", ["train.num_envs: must be a positive int, got -4"]),
    (BRAX + "train: {num_envs: 0}", ["train.num_envs", "positive int"]),
    (BRAX + "train: {num_envs: 256.5}", ["train.num_envs", "int"]),
    (BRAX + "train: {num_timesteps: 5.0e7}", ["train.num_timesteps", "write 50_000_000"]),
    (BRAX + "train: {num_envs: true}", ["train.num_envs", "int, got true"]),
    (BRAX + "train: {learning_rate: 0}", ["train.learning_rate", "positive float"]),
    (BRAX + "train: {learning_rate: fast}", ["train.learning_rate", "float", '"fast"']),
    (BRAX + "train: {discounting: 1.5}", ["train.discounting", "(0, 1]"]),
    (BRAX + "train: {gae_lambda: 0}", ["train.gae_lambda", "(0, 1]"]),
    (SB3 + "train: {gamma: -0.1}", ["train.gamma", "(0, 1]"]),
    (BRAX + "train: {entropy_cost: -1.0e-3}", ["train.entropy_cost", "non-negative"]),
    (BRAX + "train: {normalize_observations: 1}", ["train.normalize_observations", "true or false"]),
    (BRAX + "train: {policy_hidden: [64, 0]}", ["train.policy_hidden", "positive ints"]),
    (BRAX + "train: {policy_hidden: 64}", ["train.policy_hidden", "list"]),
    (BRAX + "train: 5", ["train: must be a mapping"]),
    (BRAX + "train: {obs_history: 0}", ["train.obs_history", "positive int, got 0"]),
    (BRAX + "train: {obs_history: 2.5}", ["train.obs_history", "int, got 2.5"]),
    (BRAX + "train: {obs_history: 51}", ["train.obs_history: must be at most 50, got 51"]),
    (BRAX + "train: {in_loop_law: lqr}", ["train.in_loop_law: has no use without train.estimate_obs"]),
    (BRAX + "train: {in_loop_law: lqr-full}", ["train.in_loop_law: must be one of lqr-planar, lqr"]),
    (
        SB3 + "train: {obs_history: 4}",
        ["train.obs_history: unknown key for algo sb3_ppo (a key of algo brax_ppo)"],
    ),
    (
        BRAX + "train: {num_envs: 4096, batch_size: 1000, num_minibatches: 16}",
        ["train.batch_size", "must be a multiple of num_envs (4096)"],
    ),
    (
        SB3 + "train: {n_steps: 512, n_envs: 8, batch_size: 1000}",
        ["train.n_steps", "must be a multiple of batch_size (1000)"],
    ),
    (BRAX + "eval: {suite: everything}", ["eval.suite", "one of balance, drive, terrain, all"]),
    (BRAX + "eval: {episodes: 0}", ["eval.episodes", "positive int"]),
    (BRAX + "checkpoint_every: 0", ["checkpoint_every", "positive int"]),
    (BRAX + "seed: -1", ["seed", "non-negative int"]),
    ("algo: brax_ppo\n", ["task: missing", "balance, drive"]),
    ("task: balance\n", ["algo: missing", "brax_ppo, sb3_ppo"]),
    ("task: walk\nalgo: brax_ppo\n", ["task: must be one of balance, drive"]),
    ("task: balance\nalgo: ppo\n", ["algo: must be one of brax_ppo, sb3_ppo"]),
    ("- task: balance\n", ["top level must be a mapping", "got a list"]),
    ("", ["top level must be a mapping", "empty file"]),
    ("task: balance\nalgo: [brax_ppo\n", ["YAML syntax error", "line"]),
    ("task: balance\ntask: drive\nalgo: brax_ppo\n", ["duplicate key", "task", "line 2"]),
    (BRAX + "env: {push_intervl_s: 1.0}", ["env.push_intervl_s", "did you mean env.push_interval_s?"]),
    (BRAX + "env: {obs_noise: {gyr: 0.1}}", ["env.obs_noise.gyr", "did you mean env.obs_noise.gyro?"]),
    (BRAX + "env: {push_interval_s: soon}", ["env.push_interval_s", "number", "default 3.0"]),
    (BRAX + "env: {latency_substeps_max: 1.5}", ["env.latency_substeps_max", "an int"]),
    (BRAX + "env: {randomize: 0}", ["env.randomize", "true or false"]),
    (BRAX + "env: {friction: 0.5}", ["env.friction", "list"]),
    (BRAX + "env: {friction: [0.5, high]}", ["env.friction[1]", "number"]),
    (BRAX + "env: {obs_noise: 0.1}", ["env.obs_noise", "mapping"]),
    (BRAX + "env: [1]", ["env: must be a mapping"]),
    (BRAX + "env: {push_speed: -1}", ["env.push_speed: must be >= 0"]),  # the envs' range check
]


@pytest.mark.parametrize("text,parts", BAD_FILES, ids=[p[0] for _, p in BAD_FILES])
def test_bad_file_is_one_line_naming_file_and_key(write, text, parts):
    path = write(text)
    message = error(path)
    assert message.startswith(f"{path}: "), message
    for part in parts:
        assert part in message, message


BAD_OVERRIDES = [
    (["train.num_envs=-4"], "override train.num_envs=-4: must be a positive int, got -4"),
    (
        ["train.num_env=256"],
        "override train.num_env=256: unknown key for algo brax_ppo (did you mean train.num_envs?)",
    ),
    (["env.push_interval_s=x"], "override env.push_interval_s=x: must be a number"),
    (["env.nope=1"], "override env.nope=1: unknown key"),
    (["train.batch_size=1000"], "override train.batch_size=1000: batch_size * num_minibatches"),
    (["train.num_envs=3000"], "override train.num_envs=3000: batch_size * num_minibatches"),
    (["seed"], "override 'seed': expected KEY=VALUE"),
    (["=3"], "override '=3': expected KEY=VALUE"),
    (["train..num_envs=3"], "override 'train..num_envs=3': expected KEY=VALUE"),
    (["train.num_envs=[1,"], "override train.num_envs=[1,: VALUE is not valid YAML"),
    (["seed=3", "seed=-3"], "override seed=-3: must be a non-negative int"),
    (["train={num_envs: -4}"], "override train={num_envs: -4}: train.num_envs: must be a positive int"),
    (["foo.bar=1"], "override foo.bar=1: foo: unknown key"),
    (["eval.sute=all"], "override eval.sute=all: unknown key (did you mean eval.suite?)"),
    (["algo=sb3_ppo", "train.batch_size=1"], "override train.batch_size=1: must be at least 2"),
]


@pytest.mark.parametrize("overrides,start", BAD_OVERRIDES, ids=[" ".join(o) for o, _ in BAD_OVERRIDES])
def test_bad_override_is_named(write, overrides, start):
    message = error(write(BRAX), overrides)
    assert message.startswith(start), message


def test_missing_and_unreadable_files(tmp_path, write):
    write(BRAX, "balance.yaml")
    message = error(tmp_path / "balanse.yaml")
    assert message.startswith(f"{tmp_path / 'balanse.yaml'}: no such config file"), message
    assert "did you mean" in message and "balance.yaml" in message
    assert error(tmp_path).startswith(f"{tmp_path}: cannot read")  # a directory
    (tmp_path / "bin.yaml").write_bytes(b"\xff\xfe\x00task")
    assert error(tmp_path / "bin.yaml").startswith(f"{tmp_path / 'bin.yaml'}: cannot read")


def test_defaults_and_types(write):
    cfg = load_config(write(BRAX))
    assert isinstance(cfg.train, BraxPPO) and cfg.train == BraxPPO()
    assert cfg.seed == 0 and cfg.eval.suite == "balance" and cfg.eval.episodes == 16
    assert cfg.env == BALANCE  # the full resolved env: defaults when nothing is overridden
    assert cfg.timesteps == 50_000_000
    assert cfg.train.obs_history == 1  # the current observation alone
    sb3 = load_config(write(SB3))
    assert isinstance(sb3.train, SB3PPO) and sb3.train == SB3PPO() and sb3.timesteps == 1_000_000
    assert BraxPPO().batch_size * BraxPPO().num_minibatches % BraxPPO().num_envs == 0
    assert SB3PPO().n_steps * SB3PPO().n_envs % SB3PPO().batch_size == 0


def test_file_values_ints_as_floats_and_yaml12_floats(write):
    text = BRAX + (
        "train: {learning_rate: 1e-3, reward_scaling: 2, policy_hidden: [32, 32]}\n"
        "env: {push_interval_s: 2, friction: [1, 2]}\n"
    )
    cfg = load_config(write(text))
    assert cfg.train.learning_rate == 1e-3 and isinstance(cfg.train.learning_rate, float)
    assert cfg.train.reward_scaling == 2.0 and isinstance(cfg.train.reward_scaling, float)
    assert cfg.train.policy_hidden == (32, 32)
    assert cfg.env.push_interval_s == 2.0 and isinstance(cfg.env.push_interval_s, float)
    assert cfg.env.friction == (1.0, 2.0) and all(isinstance(v, float) for v in cfg.env.friction)


def test_overrides_are_applied_in_order(write):
    path = write(BRAX + "train: {num_envs: 256, batch_size: 256, num_minibatches: 8}\n")
    overrides = [
        "seed=3",
        "train.num_envs=512",
        "train.learning_rate=1e-4",
        "env.push_interval_s=2.0",
        "env.obs_noise.gyro=0.1",
        "eval.suite=all",
        "train.policy_hidden=[16, 16]",
        "seed=4",
    ]
    cfg = load_config(path, overrides)
    assert cfg.seed == 4 and cfg.train.num_envs == 512 and cfg.train.batch_size == 256
    assert cfg.train.learning_rate == 1e-4 and cfg.train.policy_hidden == (16, 16)
    assert cfg.env.push_interval_s == 2.0 and cfg.env.obs_noise == {**BALANCE.obs_noise, "gyro": 0.1}
    assert cfg.eval.suite == "all"
    assert load_config(path, ["train.num_envs = 512"]).train.num_envs == 512  # spaces around the key
    assert load_config(path, ["algo=sb3_ppo", "train={}"]).train == SB3PPO()


def test_override_into_an_absent_section(write):
    cfg = load_config(write(BRAX), ["eval.episodes=4"])
    assert cfg.eval.episodes == 4


def test_round_trip(write, tmp_path):
    cfg = load_config(
        write(BRAX),
        [
            "train.learning_rate=1.5e-5",
            "env.friction=[0.3, 0.9]",
            "seed=7",
            "train.value_hidden=[8]",
            "checkpoint_every=123",
        ],
    )
    (tmp_path / "out.yaml").write_text(dump_config(cfg))
    again = load_config(tmp_path / "out.yaml")
    assert again == cfg and again.to_dict() == cfg.to_dict()
    sb3 = load_config(write(SB3))
    (tmp_path / "sb3.yaml").write_text(dump_config(sb3))
    assert load_config(tmp_path / "sb3.yaml") == sb3
    assert list(cfg.to_dict()) == [
        "task",
        "algo",
        "seed",
        "env",
        "train",
        "eval",
        "checkpoint_every",
        "keep_checkpoints",
    ]
    assert not list((tmp_path / "out").glob(".*"))  # no temp file left behind


@pytest.mark.parametrize("path", CONFIGS, ids=[p.name for p in CONFIGS])
def test_shipped_configs_load(path):
    cfg = load_config(path)
    assert cfg.task in envs.tasks.names() and cfg.algo in C.ALGOS


def test_shipped_configs_expected():
    names = {p.stem for p in CONFIGS}
    assert {"balance", "drive", "balance_sb3", "drive_sb3", "balance_quick"} <= names
    quick = load_config(CONFIGS[0].parent / "balance_quick.yaml").train
    assert quick.num_envs == 256 and quick.num_timesteps <= 5_000_000


def test_shipped_configs_with_real_env_defaults_and_no_jax():
    """With the real envs.default_config, in a fresh process: all load, and no jax/brax/mjx is imported."""
    code = textwrap.dedent(f"""
        import sys
        from twowheel.train.config import load_config
        for path in {[str(p) for p in CONFIGS]!r}:
            load_config(path)
        heavy = sorted(m for m in ("jax", "brax", "mujoco.mjx", "torch") if m in sys.modules)
        print("HEAVY", heavy)
    """)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr  # an ImportError on the light path fails here
    assert "HEAVY []" in out.stdout, f"validating a config imported {out.stdout.strip()}"


def test_config_is_frozen(write):
    cfg = load_config(write(BRAX))
    with pytest.raises(AttributeError):
        cfg.seed = 1  # type: ignore[misc]
    assert isinstance(cfg, Config)


# Each shipped run was trained from its config in configs/ (keep_checkpoints aside: the GPU runs
# keep every eval's checkpoint for the parity benchmark; and eval, which sets only the report at the
# run's end: a shipped run's report is remade at 16 episodes on C MuJoCo, BENCHMARKS `cmd-c-report`).
# shipped-drive-terrain-cpu predates the terrain config's current reward and is kept for its figures
# (checkpoints/README.md).
SHIPPED_FROM = {
    "shipped-balance": "balance",
    "shipped-balance-cpu": "balance_quick",
    "shipped-balance-robust": "balance_robust",
    "shipped-drive": "drive",
    "shipped-drive-cpu": "drive_quick",
    "shipped-drive-terrain": "drive_terrain",
}


@pytest.mark.parametrize("run, config", SHIPPED_FROM.items(), ids=list(SHIPPED_FROM))
def test_shipped_runs_were_trained_from_their_configs(run, config):
    root = CONFIGS[0].parent.parent
    ran = load_config(root / "checkpoints" / run / "config.yaml").to_dict()
    ours = load_config(root / "configs" / f"{config}.yaml").to_dict()
    for key in ("keep_checkpoints", "eval"):
        ran.pop(key), ours.pop(key)
    assert ran == ours
