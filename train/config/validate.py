"""The pieces of config validation (train/config/__init__.py): field constraints, where a value came from, and
one value's check.

Every message is one line that names the file or the override that set the key; every number must
be finite (YAML reads .inf and .nan as floats, and no setting of a run means infinity).
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import typing
from collections.abc import Callable, Sequence
from typing import Any, NoReturn


# Field constraints live next to the fields: positive(4096) is "a default of 4096, must be > 0".
def positive(default):
    return dataclasses.field(default=default, metadata={"check": "positive"})


def nonneg(default):
    return dataclasses.field(default=default, metadata={"check": "nonneg"})


def unit(default):
    return dataclasses.field(default=default, metadata={"check": "unit"})


def one_of(default, *choices):
    """A default that must be one of `choices`, or of what `choices`' one function returns when a
    value is checked (a registry's names: what is registered by then)."""
    return dataclasses.field(default=default, metadata={"choices": _choices(choices)})


def required_one_of(*choices):
    """No default, and one of `choices` (or of what their one function returns), as one_of."""
    return dataclasses.field(metadata={"choices": _choices(choices)})


def _choices(choices: tuple) -> tuple | Callable[[], Sequence[str]]:
    return choices[0] if len(choices) == 1 and callable(choices[0]) else choices


def choices_of(f: dataclasses.Field) -> tuple[str, ...]:
    """The values a one_of field takes now (empty: any)."""
    choices = f.metadata.get("choices", ())
    return tuple(choices() if callable(choices) else choices)


class ConfigError(Exception):
    """A bad config file or override; the message is one line naming the file/override and key."""


class Context:
    """Where each value came from, so an error names the file or the override that set it."""

    def __init__(self, source: str):
        self.source = source
        self.overrides: list[tuple[tuple[str, ...], tuple[str, ...], str]] = []  # (set path, key, text)

    def where(self, path: tuple[str, ...]) -> str:
        for opath, key, text in reversed(self.overrides):  # the last override of a key wins
            if path == opath or (opath == key and path[: len(key)] == key):
                return f"override {text}" + (f": {dotted(path)}" if path != key else "")
        return self.source + (f": {dotted(path)}" if path else "")

    def from_override(self, path: tuple[str, ...]) -> bool:
        return self.where(path).startswith("override ")

    def fail(self, path: tuple[str, ...], message: str) -> NoReturn:
        raise ConfigError(f"{self.where(path)}: {message}")


def dotted(path: Sequence[str]) -> str:
    return ".".join(path).replace(".[", "[")


def show(value: Any) -> str:
    """A value as the user wrote it in YAML (true, null, 'text', [1, 2], .inf)."""
    if isinstance(value, float) and not math.isfinite(value):
        return ".nan" if math.isnan(value) else ("-" if value < 0 else "") + ".inf"
    try:
        text = json.dumps(value)
    except (TypeError, ValueError):
        text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def check_field(cls, f: dataclasses.Field, value: Any, path: tuple[str, ...], ctx: Context) -> Any:
    """Type- and range-check one schema field; return the value in its canonical type."""
    kind = _hints(cls)[f.name]
    check, choices = f.metadata.get("check"), choices_of(f)
    adjective = {"positive": "positive ", "nonneg": "non-negative "}.get(check, "")
    if kind is bool:
        if not isinstance(value, bool):
            ctx.fail(path, f"must be true or false, got {show(value)}")
        return value
    if kind is str:
        if not isinstance(value, str) or (choices and value not in choices):
            ctx.fail(path, f"must be one of {', '.join(choices)}, got {show(value)}")
        return value
    if kind is int:
        if not is_int(value) or not _in_range(value, check):
            integral = isinstance(value, float) and value.is_integer() and _in_range(value, check)
            hint = f" (write {int(value):_})" if integral else ""
            ctx.fail(path, f"must be a {adjective}int, got {show(value)}{hint}")
        return value
    if kind is float:
        ok = is_number(value) and math.isfinite(value) and _in_range(value, check)
        if not ok:
            what = "a float in (0, 1]" if check == "unit" else f"a finite {adjective}float"
            ctx.fail(path, f"must be {what}, got {show(value)}")
        return float(value)
    if kind == tuple[int, ...]:
        if not isinstance(value, list | tuple) or not value or not all(is_int(v) and v > 0 for v in value):
            ctx.fail(path, f"must be a non-empty list of positive ints (layer sizes), got {show(value)}")
        return tuple(value)
    raise TypeError(f"no check for {cls.__name__}.{f.name}: {kind}")  # a schema bug, not user input


@functools.cache
def _hints(cls) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _in_range(v: float, check: str | None) -> bool:
    return {"positive": v > 0, "nonneg": v >= 0, "unit": 0 < v <= 1}.get(check, True)


def nonfinite(value: Any, path: tuple[str, ...]) -> tuple[tuple[str, ...], float] | None:
    """(path, value) of the first .inf or .nan inside `value` (a number, list or mapping), or None."""
    if isinstance(value, float) and not math.isfinite(value):
        return path, value
    items = value.items() if isinstance(value, dict) else enumerate(value) if isinstance(value, list) else ()
    for key, item in items:
        found = nonfinite(item, (*path, str(key) if isinstance(value, dict) else f"[{key}]"))
        if found is not None:
            return found
    return None


def plain(value: Any) -> Any:
    """Deep copy with tuples as lists, so a config survives a YAML round trip unchanged."""
    if isinstance(value, dict):
        return {k: plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [plain(v) for v in value]
    return value
