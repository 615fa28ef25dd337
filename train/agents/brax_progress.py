"""What our Brax-PPO backend reads around `brax.training.agents.ppo.train`: compile time, episodes.

- CompileClock: seconds JAX spent tracing and compiling (jax.monitoring), so reports keep compile
  time apart from training time.
- TrainingEpisodes: the training rollouts' finished episodes, as brax's own EpisodeMetricsLogger
  hands them to `progress_fn` (evals off), and a heartbeat between reports.
Both only listen: nothing of brax or jax is replaced.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from typing import Any

import jax

from ..runs.metrics import HEARTBEAT_S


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


class TrainingEpisodes:
    """The training rollouts' finished episodes, from brax's EpisodeMetricsLogger (evals off).

    With `log_training_metrics` brax calls `progress_fn(env_steps, metrics)` from a host callback
    after every training step, `metrics` holding `episode/<key>` means over its last 100 finished
    episodes (`sum_reward`, `length`, each `reward/<term>`) and `episode/sps`. `update` keeps the
    newest of them and calls `heartbeat(env_steps)` every `beat_s` seconds, so a person sees
    progress between reports (a CPU epoch can take minutes); `take` gives them under the
    evaluator's keys (`eval/episode_reward`, `eval/episode_length`, ...).
    """

    KEY = "episode/sps"  # in every call of brax's logger, in no other progress_fn call

    def __init__(self, heartbeat: Callable[[int], None] | None = None, beat_s: float = HEARTBEAT_S):
        self._lock = threading.Lock()
        self._means: dict[str, float] = {}
        self._heartbeat, self._beat_s, self._last_beat = heartbeat, beat_s, time.time()

    def update(self, env_steps: int, metrics: dict[str, Any]) -> None:
        """One call of brax's logger: its running means, and a heartbeat when one is due."""
        means = {k[len("episode/") :]: float(v) for k, v in metrics.items() if k != self.KEY}
        with self._lock:
            self._means.update(means)
        if self._heartbeat is not None and time.time() - self._last_beat >= self._beat_s:
            self._last_beat = time.time()
            self._heartbeat(int(env_steps))

    def mean_reward(self) -> float | None:
        """Mean return of the last finished episodes (None before any finished)."""
        with self._lock:
            return self._means.get("sum_reward")

    def take(self) -> dict[str, float]:
        """The means under the evaluator's keys; {} before any episode finished."""
        self._last_beat = time.time()  # a report is a line too: the next heartbeat is a period away
        with self._lock:
            means = dict(self._means)
        return {
            ("eval/episode_reward" if k == "sum_reward" else f"eval/episode_{k}"): v for k, v in means.items()
        }
