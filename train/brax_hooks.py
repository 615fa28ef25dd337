"""What our Brax-PPO backend adds around `brax.training.agents.ppo.train`: timing, progress, hooks.

- CompileClock: seconds JAX spent tracing and compiling, so reports keep compile time apart.
- RecentEpisodes: the training rollouts' finished episodes (evals off) and a heartbeat.
- brax_hooks: the evaluator, episode logger and jax shims brax reads at call time, set for one call.
"""

from __future__ import annotations

import contextlib
import math
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any

import jax
import numpy as np
from brax.training import acting
from brax.training import logger as brax_logger

from twowheel.train import jax_compat
from twowheel.train.metrics import HEARTBEAT_S


class CompileClock:
    """Seconds JAX spent tracing, lowering and compiling, from jax.monitoring durations."""

    _EVENTS = ("jaxpr_trace_duration", "jaxpr_to_mlir_module_duration", "backend_compile_duration")
    _spans: list[tuple[float, float]] = []
    _active = 0
    _lock = threading.Lock()
    _registered = False

    @classmethod
    def _listen(cls, event: str, duration: float, **_: Any) -> None:
        # jax reports a duration as its span ends, so the span is (now - duration, now)
        if cls._active and event.rsplit("/", 1)[-1] in cls._EVENTS:
            end = time.time()
            with cls._lock:
                cls._spans.append((end - duration, end))

    @classmethod
    def start(cls) -> None:
        """Begin collecting spans (listeners cannot be removed cheaply, so register once)."""
        if not cls._registered:
            jax.monitoring.register_event_duration_secs_listener(cls._listen)
            cls._registered = True
        with cls._lock:
            if not cls._active:
                cls._spans = []
            cls._active += 1

    @classmethod
    def stop(cls) -> None:
        """Stop collecting."""
        with cls._lock:
            cls._active = max(cls._active - 1, 0)

    @classmethod
    def seconds(cls, t0: float, t1: float) -> float:
        """Length of the union of spans inside [t0, t1]: nested traces (jit in jit) count once."""
        with cls._lock:
            spans = sorted((max(a, t0), min(b, t1)) for a, b in cls._spans if b > t0 and a < t1)
        total, end = 0.0, -math.inf
        for a, b in spans:
            if b > end:
                total += b - max(a, end)
                end = b
        return total


class TwoWheelEvaluator(acting.Evaluator):
    """brax's Evaluator with its first eval state committed to a device, as all later ones are."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        # The first state comes uncommitted out of jit(reset); later ones come committed (they
        # follow the committed params) and jit compiles once per commitment: this saves a compile.
        self._eval_state_to_donate = jax.device_put(self._eval_state_to_donate, jax.local_devices()[0])


class NoEvaluator:
    """Stands in for brax's Evaluator when evals are off: its constructor compiles a batched reset."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        pass


class RecentEpisodes:
    """The training rollouts' last finished episodes, in place of brax's EpisodeMetricsLogger.

    With evals off brax hands every training step's episode sums and done flags ([T, B] arrays)
    to `update_episode_metrics` from a host callback. brax's own logger keeps a 100-episode window
    and calls progress_fn itself every training step; this keeps a window of `size` episodes (one
    per env) for our progress reports. A window, not "since the last report": envs start together,
    so time-outs come in bursts, and a report between bursts would see only the episodes that fell.
    The same callback counts env steps and calls `heartbeat(steps)` every `beat_s` seconds, so a
    person sees progress between reports (a CPU epoch can take minutes).
    """

    def __init__(
        self, size: int, heartbeat: Callable[[int], None] | None = None, beat_s: float = HEARTBEAT_S
    ):
        self._lock = threading.Lock()
        self._size = size
        self._window: dict[str, np.ndarray] = {}
        self._new = 0
        self._steps = 0
        self._heartbeat, self._beat_s, self._last_beat = heartbeat, beat_s, time.time()

    def update_episode_metrics(self, episode_metrics: dict, dones: Any, train_metrics: dict) -> None:
        done = np.asarray(dones) > 0
        n = int(done.sum())
        with self._lock:
            self._steps += done.size  # one done flag per env step
            if n:
                self._new += n
                for k, v in episode_metrics.items():
                    old = self._window.get(k, np.zeros(0))
                    self._window[k] = np.concatenate([old, np.asarray(v, np.float64)[done]])[-self._size :]
        if self._heartbeat is not None and time.time() - self._last_beat >= self._beat_s:
            self._last_beat = time.time()
            self._heartbeat(self._steps)

    def mean_reward(self) -> float | None:
        """Mean return over the window (None before any episode finished)."""
        with self._lock:
            sums = self._window.get("sum_reward")
        return None if sums is None or not len(sums) else float(sums.mean())

    def take(self) -> dict[str, float]:
        """Means over the window under the evaluator's keys (`eval/episode_reward`, ...); {} before any."""
        self._last_beat = time.time()  # a report is a line too: the next heartbeat is a period away
        with self._lock:
            window, new, self._new = dict(self._window), self._new, 0
        if not window:
            return {}
        out = {"eval/episodes": float(new)}  # finished since the last report
        for k, v in window.items():
            out["eval/episode_reward" if k == "sum_reward" else f"eval/episode_{k}"] = float(v.mean())
        return out


@contextlib.contextmanager
def brax_hooks(run_evals: bool, episodes: RecentEpisodes | None) -> Iterator[None]:
    """For one `ppo.train` call: the jax shims brax needs, our evaluator and episode logger.

    brax 0.14.2's PPO takes neither an evaluator nor an episode logger as an argument; it reads
    `acting.Evaluator` and `logger.EpisodeMetricsLogger` from their modules at call time. They are
    set here for the call and put back after it, as the jax shims are: nothing outlives the call.
    - Evaluator: `TwoWheelEvaluator` (one compile fewer) with evals on; `NoEvaluator` with them off,
      whose constructor would otherwise compile a batched reset for nothing.
    - Episode logger (evals off): `episodes`, the window our progress reports read.
    - force: jax 0.9's own device_put_replicated lays arrays out on a mesh axis pmap doesn't use,
      so brax's training epoch compiled twice (measured); the shim places them as pmap does.
    """
    saved = acting.Evaluator, brax_logger.EpisodeMetricsLogger
    acting.Evaluator = TwoWheelEvaluator if run_evals else NoEvaluator
    if episodes is not None:
        brax_logger.EpisodeMetricsLogger = lambda **_: episodes
    try:
        with jax_compat.patched(force=True):
            yield
    finally:
        acting.Evaluator, brax_logger.EpisodeMetricsLogger = saved
