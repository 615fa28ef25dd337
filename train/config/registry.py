"""The training algorithms and the classical laws, each named once, with what differs between them.

    spec = registry.algo(cfg.algo)                # ValueError naming the known ones for any other
    spec.schema()                                 # its `train` section's defaults (BraxPPO, SB3PPO)
    registry.resolve(spec.trainer)(cfg, run, ...) # its trainer, imported on this first use

An algorithm (ALGOS) is its `train` schema, where it trains, the format of its checkpoints, and the
code above this layer that trains it, checks a resume against its checkpoint, sizes its memory and
makes its controller. A law (LAWS) is a classical controller (`twowheel eval lqr`), which a policy
may also train with in its loop (`train.in_loop_law`). That code is named by "module:attribute"
references, imported where they are used: this module sits in train/'s lowest layer, where config
validation reads it, so validating a config loads no jax, brax or torch and each algorithm's
libraries load for its runs only. Nothing outside this module compares against the names and kinds
here (tests/test_registry.py): a third algorithm is one more entry in ALGOS.
"""

from __future__ import annotations

import importlib
import math
from dataclasses import dataclass
from typing import Any

from .validate import Context, nonneg, one_of, positive, unit

# --- the classical laws --------------------------------------------------------------------------


@dataclass(frozen=True)
class Law:
    """One classical controller: its law's class, and whether a policy can train with it in its loop."""

    name: str  # the controller's name on the command line and in reports
    law: str  # "module:Class" of train/laws/: Class.build(mjcf model, ctrl_dt[, env config])
    in_loop: bool = False  # a filtered law (state between steps): a value of train.in_loop_law
    in_loop_default: bool = False  # train.in_loop_law where a config names none


_LAWS = (
    # the planar law's wheels and the full model's LQR on the legs (they hold roll and height)
    Law("lqr", "twowheel.train.laws.full_lqr:FullLQR", in_loop=True),
    # a Kalman filter and the gain-scheduled LQR of the planar model, the legs held at the command
    Law("lqr-planar", "twowheel.train.laws.estimator:FilteredLQR", in_loop=True, in_loop_default=True),
    # that LQR on the raw readings: no filter, no state
    Law("lqr-raw", "twowheel.train.laws.lqr:LQRPolicy"),
)
LAWS: dict[str, Law] = {law.name: law for law in _LAWS}
# the filtered laws, the default first: the schemas' in_loop_law choices
IN_LOOP_LAWS = tuple(
    sorted((n for n, law in LAWS.items() if law.in_loop), key=lambda n: not LAWS[n].in_loop_default)
)
LAW_KIND = "lqr"  # the `kind` of every law's controller and exported file
FILE_KIND = "exported"  # the `kind` of a controller read from an exported policy file

# --- the `train` sections ------------------------------------------------------------------------

MAX_OBS_HISTORY = 50  # frames: one second of control steps at 50 Hz


@dataclass(frozen=True)
class BraxPPO:
    """Brax PPO on the MJX env (arguments of brax.training.agents.ppo.train); sized for one GPU."""

    num_timesteps: int = positive(50_000_000)  # env steps in total
    num_envs: int = positive(4096)  # parallel MJX envs
    batch_size: int = positive(1024)  # envs per minibatch (x unroll_length steps each)
    num_minibatches: int = positive(16)  # minibatches per update
    unroll_length: int = positive(20)  # env steps per rollout segment
    num_updates_per_batch: int = positive(4)  # passes (epochs) over each batch
    learning_rate: float = positive(3e-4)
    entropy_cost: float = nonneg(1e-3)
    discounting: float = unit(0.97)  # gamma, per control step
    gae_lambda: float = unit(0.95)
    clipping_epsilon: float = positive(0.2)
    reward_scaling: float = positive(1.0)
    normalize_observations: bool = True
    max_grad_norm: float = positive(1.0)
    policy_hidden: tuple[int, ...] = positive((128, 128, 128, 128))
    value_hidden: tuple[int, ...] = positive((256, 256, 256, 256, 256))
    num_evals: int = positive(10)  # evaluations over the run (brax's progress points)
    # false: no evaluator (its episode-long unroll is about a third of a launch's compile); progress
    # then comes from the episodes the training rollouts finished (stochastic policy, as SB3's)
    run_evals: bool = True
    num_eval_envs: int = positive(128)  # envs of brax's evaluator, one episode each (run_evals)
    # true: an asymmetric actor-critic; the value net sees the true state and the episode's hidden
    # draws (envs.transition.privileged), the policy the noisy sensors
    privileged_critic: bool = False
    # observation frames the policy sees, the current one included (1: the current alone). The env's
    # observation holds the last action, so the frames are an observation-and-action history; the
    # exported policy keeps it as its state (train/laws/mlp_torch.py HistoryMLP). SB3 PPO has no such key.
    obs_history: int = positive(1)
    # true: the policy also sees in_loop_law's Kalman estimate, filtered with the env (laws/in_loop.py)
    estimate_obs: bool = False
    # > 0: residual PPO on in_loop_law: the env gets clip(law + residual_scale * policy, -1, 1), and
    # the policy's output layer starts at zero, so the untrained policy is the law (0: plain PPO)
    residual_scale: float = nonneg(0.0)
    # the classical law in the loop of estimate_obs and residual_scale: the planar one (its legs
    # held), or the full model's (its legs hold roll and height too)
    in_loop_law: str = one_of(IN_LOOP_LAWS[0], *IN_LOOP_LAWS)
    episode_length: int = positive(1000)  # env steps per episode
    action_repeat: int = positive(1)

    def check(self, ctx: Context) -> None:
        """What brax asserts (batch arithmetic) or would run past the budget: refused before a compile."""
        if self.obs_history > MAX_OBS_HISTORY:
            ctx.fail(("train", "obs_history"), f"must be at most {MAX_OBS_HISTORY}, got {self.obs_history}")
        _check_in_loop(self, ctx)
        b, m, n = self.batch_size, self.num_minibatches, self.num_envs
        if b * m % n:
            msg = f"batch_size * num_minibatches ({b} * {m} = {b * m}) must be a multiple of num_envs ({n})"
            _fail_first_set(ctx, ("batch_size", "num_minibatches", "num_envs"), msg)
        # each evaluation after the first ends an epoch of whole updates, so more of them than
        # updates would run an update per evaluation, far past the budget
        per_update = b * m * self.unroll_length * self.action_repeat
        updates = math.ceil(self.num_timesteps / per_update)
        if self.num_evals - 1 > updates:
            ctx.fail(
                ("train", "num_evals"),
                f"must be at most {updates + 1:,d}: {self.num_timesteps:,d} env steps make {updates:,d} "
                f"update{'s' * (updates != 1)} of {per_update:,d} (batch_size * num_minibatches * "
                f"unroll_length * action_repeat) and brax runs one or more per evaluation after the first: "
                f"{self.num_evals:,d} would run {(self.num_evals - 1) * per_update:,d} env steps",
            )


@dataclass(frozen=True)
class SB3PPO:
    """stable-baselines3 PPO on the Gymnasium env over C MuJoCo (arguments of sb3.PPO); CPU-sized."""

    total_timesteps: int = positive(1_000_000)  # env steps in total
    n_envs: int = positive(8)  # parallel Gymnasium envs
    n_steps: int = positive(512)  # steps per env per rollout
    batch_size: int = positive(512)  # minibatch size
    n_epochs: int = positive(10)
    learning_rate: float = positive(3e-4)
    gamma: float = unit(0.99)
    gae_lambda: float = unit(0.95)
    ent_coef: float = nonneg(0.0)
    clip_range: float = positive(0.2)
    max_grad_norm: float = positive(0.5)
    net_arch: tuple[int, ...] = positive((64, 64))  # hidden layers of policy and value nets
    log_every: int = positive(10_000)  # env steps between metrics.jsonl lines
    estimate_obs: bool = False  # as BraxPPO's: the law's estimate beside the observation
    residual_scale: float = nonneg(0.0)  # as BraxPPO's: residual PPO on the law (action_net starts at zero)
    in_loop_law: str = one_of(IN_LOOP_LAWS[0], *IN_LOOP_LAWS)  # as BraxPPO's

    def check(self, ctx: Context) -> None:
        """What SB3 asserts (batch arithmetic): refused in a second, not after the envs start."""
        if self.batch_size < 2:  # SB3 normalizes advantages per minibatch
            ctx.fail(("train", "batch_size"), f"must be at least 2 (SB3 asserts it), got {self.batch_size}")
        _check_in_loop(self, ctx)
        s, n, b = self.n_steps, self.n_envs, self.batch_size
        if s * n % b:
            msg = f"n_steps * n_envs ({s} * {n} = {s * n}) must be a multiple of batch_size ({b})"
            _fail_first_set(ctx, ("n_steps", "n_envs", "batch_size"), msg)


def _check_in_loop(train: BraxPPO | SB3PPO, ctx: Context) -> None:
    if train.in_loop_law != IN_LOOP_LAWS[0] and not (train.estimate_obs or train.residual_scale):
        ctx.fail(("train", "in_loop_law"), "has no use without train.estimate_obs or train.residual_scale")


def _fail_first_set(ctx: Context, keys: tuple[str, ...], msg: str) -> None:
    """Fail naming the first of `keys` an override set (the user's latest choice), else the first."""
    paths = [("train", k) for k in keys]
    ctx.fail(next((p for p in paths if ctx.from_override(p)), paths[0]), msg)


# --- the algorithms ------------------------------------------------------------------------------


@dataclass(frozen=True)
class Algo:
    """One training algorithm: the config's `algo`, and the `kind` of its checkpoints' controllers
    and exported files. The references' signatures are the same for every algorithm."""

    name: str
    schema: type  # the `train` section: a frozen dataclass of checked fields, with check(ctx)
    length_key: str  # the schema's training length in env steps (the one key --resume may change)
    sim: str  # where it trains: "mjx" (on jax's devices; MJX is imported first) or "mujoco" (C, CPU)
    checkpoint_format: str  # meta.json's "format" of its checkpoints
    # train(cfg, run, meta, restore, progress) -> a result with step, compile_s and train_s
    trainer: str
    # config_mismatch(payload, hp, frame) -> (key, the checkpoint's value, the config's) or None
    resume_check: str
    # sizes(hp, frame, mjcf model, MjData bytes) -> agents.memory.Sizes
    memory: str
    # a Controller class: from_checkpoint(name, payload, cfg, step), from_result(name, result, cfg)
    controller: str


_ALGOS = (
    Algo(
        name="brax_ppo",
        schema=BraxPPO,
        length_key="num_timesteps",
        sim="mjx",
        checkpoint_format="brax-pickle",
        trainer="twowheel.train.agents.brax_run:train_run",
        resume_check="twowheel.train.agents.brax_run:config_mismatch",
        memory="twowheel.train.agents.memory:brax_sizes",
        controller="twowheel.train.controllers.brax_policy:BraxPolicy",
    ),
    Algo(
        name="sb3_ppo",
        schema=SB3PPO,
        length_key="total_timesteps",
        sim="mujoco",
        checkpoint_format="sb3-zip",
        trainer="twowheel.train.agents.sb3_ppo:train_run",
        resume_check="twowheel.train.agents.sb3_ppo:config_mismatch",
        memory="twowheel.train.agents.memory:sb3_sizes",
        controller="twowheel.train.controllers.sb3_policy:SB3Policy",
    ),
)
ALGOS: dict[str, Algo] = {a.name: a for a in _ALGOS}
POLICY_KINDS = (*ALGOS, LAW_KIND)  # the kinds an exported policy file may have


def algo(name: str) -> Algo:
    """The algorithm `name`; ValueError naming the known ones for any other."""
    try:
        return ALGOS[name]
    except KeyError:
        raise ValueError(f"unknown algo {name!r} (known: {', '.join(ALGOS)})") from None


def resolve(ref: str) -> Any:
    """The object a "module:attribute" (or "module:Class.attribute") reference names, imported now."""
    module, _, attr = ref.partition(":")
    obj = importlib.import_module(module)
    for part in attr.split("."):
        obj = getattr(obj, part)
    return obj
