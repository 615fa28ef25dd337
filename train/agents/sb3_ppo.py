"""SB3-PPO training backend: stable-baselines3 2.9 PPO("MlpPolicy") on the Gymnasium env over C MuJoCo.

The twin of `train.agents.brax_ppo`: the same `train(...)` shape, the same progress-dict keys
(compile_s is always 0 here), checkpoints as bytes (the `PPO.save` zip). No observation
normalization: the env's observations are already O(1)-scaled, so the policy is obs -> MLP ->
action, nothing else.

Checkpoints are taken at rollout boundaries (just before a rollout starts, i.e. right after the PPO
update that used every step counted so far) once `checkpoint_every` more env steps have passed, and
once more at the end: a checkpoint's step is exactly the number of env steps its params were trained
on. The zip holds policy, value net and Adam state, so a resumed run continues the optimizer too
(unlike brax); it gets fresh environments (reset on load) and a fresh seed derived from (seed, step).

Vectorized env: one train.agents.vec_env.BatchVecEnv, every env in this process and each numpy call
of the task code made once for all of them (envs/cpu_batch.py; only mj_step runs env by env), with
DummyVecEnv's semantics (tests/test_vec_env.py). On the project's 2-core machine it steps faster
than DummyVecEnv over one TwoWheelGymEnv per env, the more so the more envs, and SubprocVecEnv does
not win there (its workers take seconds to start); several batches in worker processes would be the
way to use more cores. BENCHMARKS.md holds its env steps/s (sb3_balance_env_steps_per_s_n8).
"""

from __future__ import annotations

import dataclasses
import io
import json
import time
import zipfile
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecMonitor

from ...envs.config import EnvConfig
from ..runs import stop
from .stack import PolicyStack
from .vec_env import BatchVecEnv

if TYPE_CHECKING:
    from ..config import Config
    from ..runs.run_dir import RunDir

ProgressCb = Callable[[dict[str, Any]], None]
CheckpointCb = Callable[[int, bytes], None]


@dataclasses.dataclass
class TrainResult:
    """What `train` returns: the trained model, its final checkpoint bytes and the run's timing."""

    model: PPO
    payload: bytes  # model.save zip of the final model (what the last checkpoint_cb got)
    step: int  # env steps, counting those of the restored run
    metrics: dict[str, Any]  # the last progress dict ({} when nothing was left to train)
    compile_s: float  # always 0.0: nothing is compiled (kept for the brax twin's shape)
    train_s: float  # seconds inside PPO.learn, checkpoint and progress callbacks excluded
    wall_s: float  # seconds of the whole call, env start-up included


def make_vec_env(env_cfg: EnvConfig, n_envs: int, stack: PolicyStack | None = None) -> VecMonitor:
    """`n_envs` envs of a resolved env config in a VecMonitor: one train.agents.vec_env.BatchVecEnv
    (see above), wrapped as the policy of `stack` trains on it (the env's own observation and action
    without one)."""
    venv = BatchVecEnv(env_cfg, n_envs)
    return VecMonitor(venv if stack is None else stack.wrap_vec_env(venv))


class _Callback(BaseCallback):
    """Progress every log_every env steps, checkpoints at rollout starts, episode stats per window."""

    def __init__(self, run: _Run) -> None:
        super().__init__(verbose=0)
        self.run = run

    def _on_training_start(self) -> None:
        self.run.learn_start = time.time()
        n = self.training_env.num_envs
        self.run.term_sums = [dict() for _ in range(n)]

    def _on_rollout_start(self) -> None:
        run = self.run
        # The logger still holds the values of the last PPO update (dumped after the rollout).
        run.training = {
            "training/" + k.split("/", 1)[1]: float(v)
            for k, v in self.model.logger.name_to_value.items()
            if k.startswith("train/") and np.ndim(v) == 0
        }
        if self.num_timesteps >= run.next_ckpt:
            run.checkpoint(self.model)

    def _on_step(self) -> bool:
        run = self.run
        if stop.requested():  # SIGINT/SIGTERM: keep what was learned, end learn() cleanly
            run.checkpoint(self.model)
            return False
        infos, dones = self.locals["infos"], self.locals["dones"]
        for i, info in enumerate(infos):
            sums = run.term_sums[i]
            for k, v in info.items():
                if k.startswith("reward/") or k == "nonfinite":  # nonfinite: blown-up physics
                    sums[k] = sums.get(k, 0.0) + float(v)
            if dones[i]:
                ep = info.get("episode")
                if ep is not None:  # VecMonitor's: r = sum of rewards, l = length
                    run.episodes.append((float(ep["r"]), int(ep["l"]), sums))
                run.term_sums[i] = {}
        if self.num_timesteps >= run.next_log:
            run.report(self.num_timesteps)
        return True


class _Run:
    """The bookkeeping of one `train` call: clocks, step thresholds, finished episodes."""

    def __init__(
        self,
        hp: Any,
        step0: int,
        every: int,
        checkpoint_cb: CheckpointCb | None,
        progress_cb: ProgressCb | None,
    ) -> None:
        self.t0 = time.time()
        self.learn_start = self.t0
        self.cb_s = 0.0  # seconds spent in checkpoint/progress work inside learn
        self.step0, self.total = step0, int(hp.total_timesteps)
        self.log_every, self.ckpt_every = int(hp.log_every), int(every)
        self.next_log = (step0 // self.log_every + 1) * self.log_every
        self.next_ckpt = (step0 // self.ckpt_every + 1) * self.ckpt_every
        self.checkpoint_cb, self.progress_cb = checkpoint_cb, progress_cb
        self.episodes: list[tuple[float, int, dict[str, float]]] = []  # since the last report
        self.term_sums: list[dict[str, float]] = []
        self.training: dict[str, float] = {}
        self.last: dict[str, Any] = {}
        self.last_log_step = self.last_ckpt_step = step0
        self.payload: bytes | None = None

    def train_s(self, now: float) -> float:
        return max(now - self.learn_start - self.cb_s, 0.0)

    def checkpoint(self, model: PPO) -> None:
        t = time.time()
        step = int(model.num_timesteps)
        stop.check_finite((p.detach().numpy() for p in model.policy.parameters()), step)
        buf = io.BytesIO()
        model.save(buf)
        self.payload = buf.getvalue()
        if self.checkpoint_cb is not None:
            self.checkpoint_cb(step, self.payload)
        self.last_ckpt_step = step
        self.next_ckpt = (step // self.ckpt_every + 1) * self.ckpt_every
        self.cb_s += time.time() - t

    def report(self, step: int) -> None:
        now = time.time()
        done = step - self.step0
        train_s = self.train_s(now)
        out: dict[str, Any] = {
            "step": int(step),
            "wall_s": now - self.t0,
            "compile_s": 0.0,
            "train_s": train_s,
            "steps_per_s": done / train_s if done and train_s > 0 else 0.0,
            # checkpoints and callbacks included, as brax's eta includes its evals
            "eta_s": max(self.total - step, 0) * (now - self.learn_start) / done if done else None,
            "eval/episodes": len(self.episodes),
        }
        if self.episodes:
            out["eval/episode_reward"] = float(np.mean([r for r, _, _ in self.episodes]))
            out["eval/episode_length"] = float(np.mean([n for _, n, _ in self.episodes]))
            for key in sorted({k for _, _, s in self.episodes for k in s}):
                out[f"eval/episode_{key}"] = float(np.mean([s.get(key, 0.0) for _, _, s in self.episodes]))
        out.update(self.training)
        self.episodes = []
        self.last = out
        self.last_log_step = int(step)
        self.next_log = (step // self.log_every + 1) * self.log_every
        if self.progress_cb is not None:
            self.progress_cb(out)
        self.cb_s += time.time() - now


def _policy_kwargs(hp: Any) -> dict[str, Any]:
    arch = [int(n) for n in hp.net_arch]
    return {"net_arch": {"pi": arch, "vf": list(arch)}, "activation_fn": torch.nn.Tanh}


def new_model(venv: VecMonitor, hp: Any, seed: int) -> PPO:
    """The untrained PPO("MlpPolicy") of hyperparameters `hp` on `venv` (make_vec_env)."""
    model = PPO(
        "MlpPolicy",
        venv,
        n_steps=int(hp.n_steps),
        batch_size=int(hp.batch_size),
        n_epochs=int(hp.n_epochs),
        learning_rate=float(hp.learning_rate),
        gamma=float(hp.gamma),
        gae_lambda=float(hp.gae_lambda),
        ent_coef=float(hp.ent_coef),
        clip_range=float(hp.clip_range),
        max_grad_norm=float(hp.max_grad_norm),
        use_sde=False,
        policy_kwargs=_policy_kwargs(hp),
        seed=int(seed),
        device="cpu",
        verbose=0,
    )
    if hp.residual_scale:  # residual PPO: a mean action of 0 at init, so the untrained policy is `lqr`
        with torch.no_grad():
            model.policy.action_net.weight.zero_()
            model.policy.action_net.bias.zero_()
    return model


def train(
    env_cfg: EnvConfig,
    hp: Any,
    *,
    seed: int,
    checkpoint_every: int,
    checkpoint_cb: CheckpointCb | None,
    progress_cb: ProgressCb | None,
    restore: bytes | None = None,
) -> TrainResult:
    """Train PPO on the env of `env_cfg` until hp.total_timesteps env steps; see the module docstring.

    hp: `train.registry.SB3PPO` or any object with its attributes. progress_cb(dict) every
    hp.log_every env steps and once at the end, with `step`, `wall_s`, `compile_s` (0.0), `train_s`,
    `steps_per_s` (this call's env steps / train_s), `eta_s`, `eval/episodes` (episodes finished in
    the window), and when that is > 0 `eval/episode_reward`, `eval/episode_length` and
    `eval/episode_reward/<term>` (means over those episodes of per-episode sums), plus
    `training/<loss>` from the last PPO update. checkpoint_cb(step, zip bytes) every
    `checkpoint_every` env steps (at the next rollout boundary) and at the end. `restore`: a
    checkpoint's bytes; the run continues from its step count (PPO rounds up to whole rollouts).
    """
    if checkpoint_every <= 0:
        raise ValueError(f"checkpoint_every must be positive, got {checkpoint_every}")
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # a 64x64 MLP gains nothing from a pool that fights the env for cores
    t0 = time.time()
    venv = make_vec_env(env_cfg, int(hp.n_envs), PolicyStack.build(env_cfg, hp))
    try:
        if restore is None:
            model = new_model(venv, hp, seed)
        else:
            model = PPO.load(io.BytesIO(bytes(restore)), env=venv, device="cpu", print_system_info=False)
            # fresh rollouts, not a replay of the first run's (the env resets on the first learn)
            model.set_random_seed((int(seed) * 1_000_003 + int(model.num_timesteps)) % 2**31)
        step0 = int(model.num_timesteps)
        run = _Run(hp, step0, checkpoint_every, checkpoint_cb, progress_cb)
        run.t0 = t0
        left = run.total - step0
        if left > 0:
            model.learn(left, callback=_Callback(run), reset_num_timesteps=False, progress_bar=False)
            if model.num_timesteps != run.last_ckpt_step:
                run.checkpoint(model)  # the final params
            if model.num_timesteps != run.last_log_step:
                run.report(int(model.num_timesteps))
        else:  # nothing left to train: no callbacks, as brax's twin
            run.payload = bytes(restore or b"")
        model.env = None  # its envs close below; predict needs none
        return TrainResult(
            model=model,
            payload=run.payload or b"",
            step=int(model.num_timesteps),
            metrics=run.last,
            compile_s=0.0,
            train_s=float(run.last.get("train_s", 0.0)),
            wall_s=time.time() - t0,
        )
    finally:
        venv.close()
        torch.set_num_threads(threads)


def train_run(
    cfg: Config, run: RunDir, meta: dict, restore: dict | None, progress: ProgressCb
) -> TrainResult:
    """Train `cfg` into `run` (train/config/registry.py's trainer), continuing from `restore` ({step,
    payload}); each checkpoint is the model's zip with `meta`. Raises stop.Diverged (non-finite
    parameters, not saved)."""

    def save(step: int, payload: bytes) -> None:
        run.save_checkpoint(step, payload, meta)

    return train(
        cfg.env,
        cfg.train,
        seed=cfg.seed,
        checkpoint_every=cfg.checkpoint_every,
        checkpoint_cb=save,
        progress_cb=progress,
        restore=restore["payload"] if restore else None,
    )


def config_mismatch(zip_bytes: bytes, hp: Any, obs_size: int) -> tuple[str, Any, Any] | None:
    """(key, the checkpoint's value, hp's) of a network key of `hp` a checkpoint's zip does not fit,
    or None: from the zip's `data` (JSON), before PPO.load builds a model (it keeps the zip's
    net_arch and would train that, whatever the config says). `obs_size`: the policy's input width."""
    try:
        data = json.loads(zipfile.ZipFile(io.BytesIO(zip_bytes)).read("data"))
        arch = data["policy_kwargs"]["net_arch"]["pi"]
        inputs = data["observation_space"]["_shape"][0]
    except (zipfile.BadZipFile, KeyError, TypeError, ValueError, IndexError):
        return None  # a zip of another layout: PPO.load says what it makes of it
    if list(arch) != list(hp.net_arch):
        return "train.net_arch", list(arch), list(hp.net_arch)
    if inputs != obs_size:
        return "train.estimate_obs", not hp.estimate_obs, hp.estimate_obs
    return None


def load_policy(zip_bytes: bytes) -> PPO:
    """A checkpoint's bytes -> the PPO model (CPU, no env: for predict and export)."""
    return PPO.load(io.BytesIO(bytes(zip_bytes)), device="cpu", print_system_info=False)


def deterministic_action(model: PPO, obs: np.ndarray) -> np.ndarray:
    """SB3's own deterministic policy: obs[B, obs] (or one obs[obs]) -> actions clipped to [-1, 1]."""
    actions, _ = model.predict(np.asarray(obs, np.float32), deterministic=True)
    return np.asarray(actions)
