"""The YAML dialect of configs: YAML 1.2 floats, no duplicate keys, no absurd documents.

A config is a few hundred bytes of flat sections, so the reader refuses what no config needs and
what could exhaust memory or the stack before validation starts: files over MAX_BYTES, nesting
deeper than MAX_DEPTH, and anchors/aliases (`&a`, `*a`), whose expansion can grow exponentially.
"""

from __future__ import annotations

import re
from typing import Any

import yaml

from .validate import show

MAX_BYTES = 1 << 20
MAX_DEPTH = 20


class Loader(yaml.SafeLoader):
    """SafeLoader that reads 1e-3 as a float (YAML 1.2, not 1.1), refuses duplicate keys, aliases
    and nesting deeper than MAX_DEPTH."""

    _depth = 0

    def compose_node(self, parent, index):
        if self.check_event(yaml.events.AliasEvent):
            raise yaml.composer.ComposerError(
                None,
                None,
                "anchors and aliases (&, *) are not supported in configs",
                self.peek_event().start_mark,
            )
        if self._depth >= MAX_DEPTH:
            raise yaml.composer.ComposerError(
                None, None, f"nested more than {MAX_DEPTH} levels deep", self.peek_event().start_mark
            )
        self._depth += 1
        try:
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def construct_mapping(self, node, deep=False):
        seen = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=True)
            try:
                duplicate = key in seen
            except TypeError:  # unhashable: SafeLoader reports it
                break
            if duplicate:
                raise yaml.constructor.ConstructorError(
                    None, None, f"duplicate key {show(key)}", key_node.start_mark
                )
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"),
)


class Dumper(yaml.SafeDumper):
    """Block-style mappings, lists of scalars on one line ([128, 128]): readable and diff-friendly."""

    def represent_list(self, data):
        flow = all(not isinstance(v, dict | list) for v in data)
        return self.represent_sequence("tag:yaml.org,2002:seq", data, flow_style=flow)


Dumper.add_representer(list, Dumper.represent_list)


def parse(text: str) -> Any:
    """YAML text -> plain values; yaml.YAMLError (see `problem`) for anything a config can't be."""
    if len(text) > MAX_BYTES:
        raise yaml.YAMLError(f"{len(text):,d} characters; a config is at most {MAX_BYTES:,d}")
    try:
        return yaml.load(text, Loader=Loader)  # noqa: S506 - a SafeLoader subclass
    except ValueError as e:  # an int too long for int() (Python's digit limit)
        raise yaml.YAMLError(str(e).split(";")[0]) from None


def problem(e: yaml.YAMLError) -> str:
    """A YAML error in one line: `line L, column C: what`."""
    mark = getattr(e, "problem_mark", None)
    what = getattr(e, "problem", None) or str(e)
    where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark is not None else ""
    return " ".join(f"{where}{what}".split())
