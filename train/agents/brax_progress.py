"""What our Brax-PPO backend reports of a run: compile time, progress, the training episodes.

- CompileClock: seconds JAX spent tracing and compiling (jax.monitoring), so reports keep compile
  time apart from training time.
- Progress: the progress dicts of a run from brax_loop's steps: timing with the compiles apart,
  the training episodes' means, a heartbeat between reports.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from typing import Any

import jax
import numpy as np

from ..runs.metrics import HEARTBEAT_S

STEP_PROGRAM = "jit(_training_step)"  # brax_loop.Loop.step's name in jax's compile events


class CompileClock:
    """Seconds JAX spent tracing, lowering and compiling, from jax.monitoring durations.

    Besides the spans, each program's XLA compile is summed by its name (`backend_compile_duration`
    carries `fun_name`): a program loaded from the persistent cache books its load time.
    """

    _EVENTS = ("jaxpr_trace_duration", "jaxpr_to_mlir_module_duration", "backend_compile_duration")
    _spans: list[tuple[float, float]] = []
    _programs: dict[str, float] = {}
    _active = 0
    _lock = threading.Lock()
    _registered = False

    @classmethod
    def _listen(cls, event: str, duration: float, fun_name: str = "", **_: Any) -> None:
        # jax reports a duration as its span ends, so the span is (now - duration, now)
        kind = event.rsplit("/", 1)[-1]
        if cls._active and kind in cls._EVENTS:
            end = time.time()
            with cls._lock:
                cls._spans.append((end - duration, end))
                if kind == "backend_compile_duration":
                    cls._programs[fun_name] = cls._programs.get(fun_name, 0.0) + duration

    @classmethod
    def start(cls) -> None:
        """Begin collecting spans (listeners cannot be removed cheaply, so register once)."""
        if not cls._registered:
            jax.monitoring.register_event_duration_secs_listener(cls._listen)
            cls._registered = True
        with cls._lock:
            if not cls._active:
                cls._spans, cls._programs = [], {}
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

    @classmethod
    def compiled(cls, fun_name: str) -> float:
        """Seconds XLA spent compiling (or loading) the program `fun_name` since start()."""
        with cls._lock:
            return cls._programs.get(fun_name, 0.0)


class Progress:
    """The progress dicts of one run: timing, steps/s, ETA, and the training episodes' means.

    `epoch_done(env_steps, seconds)` books an epoch (its compiles apart, from CompileClock);
    `report(step, metrics)` sends a progress dict; `heartbeat(steps_in_epoch, totals)` a short one
    between reports, when `beat_due()`; `episode_means(totals)` turns brax_loop's totals into the
    evaluator's keys (`eval/episode_reward`, `eval/episode_length`, `eval/episode_reward/<term>`).
    """

    def __init__(self, t0: float, step0: int, planned: int, send: Callable[[dict], None] | None):
        self.t0, self.step0, self.planned, self._send = t0, step0, planned, send
        self.step, self.train_s, self.train_jit_s = step0, 0.0, 0.0
        self.last: dict[str, Any] = {}
        self._means: dict[str, float] = {}
        self._last_beat = time.time()

    def epoch_done(self, env_steps: int, seconds: float) -> None:
        """An epoch of `env_steps` took `seconds`, compiles inside it counted apart."""
        end = time.time()
        jit = CompileClock.seconds(end - seconds, end)
        self.train_s += max(seconds - jit, 0.0)
        self.train_jit_s += jit
        self.step += env_steps

    def episode_means(self, totals: dict[str, Any]) -> dict[str, float]:
        """Means over the episodes in `totals` (the last ones seen if none finished)."""
        count = float(totals["episodes"])
        if count > 0:
            sums = {k[len("episode/") :]: float(v) for k, v in totals.items() if k.startswith("episode/")}
            self._means = {
                ("eval/episode_reward" if k == "sum_reward" else f"eval/episode_{k}"): v / count
                for k, v in sums.items()
            }
        return dict(self._means)

    def report(self, steps: int, metrics: dict[str, Any], epoch_s: float | None = None) -> None:
        """Send the progress dict at `steps` env steps of this run (the restored ones excluded)."""
        now = time.time()
        self._last_beat = now  # a report is a line too: the next heartbeat is a period away
        compile_s = CompileClock.seconds(self.t0, now)
        left = max(self.planned - self.step, 0)
        self.last = {
            "step": self.step0 + steps,
            "total_steps": self.planned,
            "wall_s": now - self.t0,
            "compile_s": compile_s,
            "train_jit_s": self.train_jit_s,
            # XLA's compile of the training step alone; a launch that found it in JAX's cache: its load
            "step_compile_s": CompileClock.compiled(STEP_PROGRAM),
            "train_s": self.train_s,
            "steps_per_s": steps / self.train_s if steps and self.train_s > 0 else 0.0,
            "eta_s": left * (now - self.t0 - compile_s) / steps if steps else None,  # evals included
            **{k: float(np.asarray(v)) for k, v in metrics.items() if np.ndim(v) == 0},
        }
        if self._send is not None:
            self._send(self.last)

    def beat_due(self) -> bool:
        """Whether a heartbeat is due (HEARTBEAT_S after the last line)."""
        return time.time() - self._last_beat >= HEARTBEAT_S

    def heartbeat(self, steps_in_epoch: int, totals: dict[str, Any]) -> None:
        """A short progress dict inside an epoch: steps, steps/s and ETA so far, the reward."""
        now = time.time()
        self._last_beat = now
        compile_s = CompileClock.seconds(self.t0, now)
        steps = self.step - self.step0 + steps_in_epoch
        train_s = max(now - self.t0 - compile_s, 1e-9)
        if self._send is not None:
            self._send(
                {
                    "heartbeat": True,
                    "step": self.step + steps_in_epoch,
                    "total_steps": self.planned,
                    "steps_per_s": steps / train_s,
                    "eta_s": max(self.planned - self.step - steps_in_epoch, 0) * train_s / steps,
                    "compile_s": compile_s,
                    "eval/episode_reward": self.episode_means(totals).get("eval/episode_reward"),
                }
            )
