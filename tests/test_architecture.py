"""The architecture contract: envs/ and train/'s import graph, read with ast (imports inside functions too).

- no import cycles;
- envs/ imports nothing from train/; train/'s layers import only their own layer or below, and eval
  and export do not import each other (both meet controllers through the Controller interface);
- a function-level import is of a heavy module (one that imports jax, torch, brax, SB3,
  tensorboardX, matplotlib or mujoco.mjx, directly or through project modules) or says why it is
  lazy in a `# lazy` comment on its line or on the comment/import lines just above it;
- no module over 400 lines.
Imports under `if TYPE_CHECKING:` (annotations only) are not run, so they do not count.
"""

from __future__ import annotations

import ast
import re
from dataclasses import dataclass, field
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
HEAVY = ("jax", "jaxlib", "torch", "brax", "stable_baselines3", "tensorboardX", "matplotlib", "mujoco.mjx")
MAX_LINES = 400
# train/'s layers are read from the tree: each sub-package and each module at train/'s top opens its
# docstring with "Layer N: ..." (0 the config and run directories, 1 learners and control laws,
# 2 controllers, 3 evaluation, 4 the launcher, 5 the command line), so the layers are drawn where
# the code is, and a new package says its own.
LAYER_LINE = re.compile(r"Layer (\d+): ")


def train_layers(root: Path) -> dict[str, int]:
    """train/'s top-level names (packages and modules) -> the layer their docstring declares (-1: none)."""
    layers = {}
    for path in sorted((root / "train").iterdir()):
        source = path / "__init__.py" if path.is_dir() else path
        if source.suffix != ".py" or not source.is_file() or source.name == "__init__.py" == path.name:
            continue
        doc = ast.get_docstring(ast.parse(source.read_text())) or ""
        found = LAYER_LINE.match(doc)
        layers[path.stem if path.is_file() else path.name] = int(found.group(1)) if found else -1
    return layers


TRAIN_LAYERS = train_layers(ROOT)


@dataclass
class Import:
    target: str  # a project module (twowheel.x.y) or an outside one (numpy, jax.numpy)
    line: int
    in_function: bool


@dataclass
class Module:
    name: str
    path: Path
    lines: list[str]
    imports: list[Import] = field(default_factory=list)


def module_name(root: Path, path: Path) -> str:
    """twowheel.<dotted path> of a file under `root` (a package's __init__ is the package)."""
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(["twowheel", *parts])


def read_modules(root: Path, folders: tuple[str, ...] = ("envs", "train")) -> dict[str, Module]:
    """Every module under `root`/`folders`, its imports resolved (`from pkg import sub`: the submodule)."""
    mods = {}
    for folder in folders:
        for path in sorted((root / folder).rglob("*.py")):
            text = path.read_text()
            mods[module_name(root, path)] = Module(module_name(root, path), path, text.splitlines())
    for mod in mods.values():
        tree = ast.parse("\n".join(mod.lines), str(mod.path))
        _collect(tree, mod, mods, in_function=False)
    return mods


def _collect(node: ast.AST, mod: Module, mods: dict[str, Module], in_function: bool) -> None:
    """Add `node`'s imports to `mod`, walking into functions with in_function set."""
    for child in ast.iter_child_nodes(node):
        if isinstance(child, ast.If) and ast.unparse(child.test).endswith("TYPE_CHECKING"):
            continue  # annotations only: never imported at run time
        inside = in_function or isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda)
        if isinstance(child, ast.Import):
            mod.imports += [Import(a.name, child.lineno, in_function) for a in child.names]
        elif isinstance(child, ast.ImportFrom):
            base = child.module or ""
            if child.level:
                package = mod.name if mod.path.name == "__init__.py" else mod.name.rsplit(".", 1)[0]
                base = ".".join([package.rsplit(".", child.level - 1)[0], *([base] if base else [])])
            for a in child.names:
                sub = f"{base}.{a.name}"
                target = (
                    sub if sub in mods or any(sub == h or sub.startswith(h + ".") for h in HEAVY) else base
                )
                mod.imports.append(Import(target, child.lineno, in_function))
        else:
            _collect(child, mod, mods, inside)


def heavy_modules(mods: dict[str, Module]) -> set[str]:
    """Project modules whose import (module level, followed through project modules) loads a HEAVY one."""
    heavy: set[str] = set()
    changed = True
    while changed:
        changed = False
        for mod in mods.values():
            if mod.name not in heavy and any(
                is_heavy(i.target, heavy) for i in mod.imports if not i.in_function
            ):
                heavy.add(mod.name)
                changed = True
    return heavy


def is_heavy(target: str, heavy: set[str]) -> bool:
    """Whether importing `target` loads a HEAVY library, given the heavy project modules."""
    return target in heavy or any(target == h or target.startswith(h + ".") for h in HEAVY)


def cycles(mods: dict[str, Module]) -> list[list[str]]:
    """The import cycles among project modules (each once, from a depth-first search)."""
    graph = {m.name: sorted({i.target for i in m.imports if i.target in mods}) for m in mods.values()}
    found, state, stack = [], {}, []

    def visit(name: str) -> None:
        state[name] = "open"
        stack.append(name)
        for nxt in graph[name]:
            if state.get(nxt) == "open":
                found.append(stack[stack.index(nxt) :] + [nxt])
            elif nxt not in state:
                visit(nxt)
        stack.pop()
        state[name] = "done"

    for name in graph:
        if name not in state:
            visit(name)
    return found


def has_reason(mod: Module, line: int) -> bool:
    """A `# lazy` comment on the import's line or on the comment and import lines just above it."""
    i = line - 1
    while i >= 0:
        text = mod.lines[i].strip()
        if "# lazy" in text:
            return True
        if not (text.startswith(("#", "from ", "import ")) or i == line - 1):
            return False
        i -= 1
    return False


def unreasoned_lazy_imports(mods: dict[str, Module]) -> list[str]:
    """Function-level imports of light modules that give no reason."""
    heavy = heavy_modules(mods)
    return [
        f"{mod.path.relative_to(ROOT) if mod.path.is_relative_to(ROOT) else mod.path}:{i.line} {i.target}"
        for mod in mods.values()
        for i in mod.imports
        if i.in_function and not is_heavy(i.target, heavy) and not has_reason(mod, i.line)
    ]


def train_layer(name: str) -> int | None:
    """The layer of a twowheel.train module (None: not a train module)."""
    if not name.startswith("twowheel.train"):
        return None
    top = (name.split(".")[2:] or [None])[0]
    return 0 if top is None else TRAIN_LAYERS.get(top, -1)


@pytest.fixture(scope="module")
def modules() -> dict[str, Module]:
    return read_modules(ROOT)


def test_the_import_graph_has_no_cycles(modules):
    assert cycles(modules) == []


def test_envs_import_nothing_from_train(modules):
    bad = [
        (m.name, i.target) for m in modules.values() if m.name.startswith("twowheel.envs") for i in m.imports
    ]
    assert [b for b in bad if b[1].startswith("twowheel.train")] == []


def test_train_imports_only_its_layer_or_below(modules):
    unknown = [m for m in modules if train_layer(m) == -1]
    assert unknown == [], 'open these train/ modules\' package docstring with "Layer N: "'
    upward = [
        (m.name, train_layer(m.name), i.target, train_layer(i.target))
        for m in modules.values()
        for i in m.imports
        if train_layer(m.name) is not None and (train_layer(i.target) or 0) > train_layer(m.name)
    ]
    assert upward == []


def test_train_is_folders_by_layer():
    """Every package and top module of train/ declares a layer, and the tree has the layers we draw."""
    assert all(layer >= 0 for layer in TRAIN_LAYERS.values()), TRAIN_LAYERS
    assert set(TRAIN_LAYERS.values()) == set(range(6))
    assert {n for n, layer in TRAIN_LAYERS.items() if layer <= 2} == {
        "config", "runs", "agents", "laws", "controllers"
    }  # fmt: skip


def test_eval_and_export_meet_only_through_controllers(modules):
    def part(name: str) -> str | None:
        if name.startswith("twowheel.train.eval"):
            return "eval"
        return "export" if name == "twowheel.train.controllers.export" else None

    crossing = [
        (m.name, i.target)
        for m in modules.values()
        for i in m.imports
        if {part(m.name), part(i.target)} == {"eval", "export"}
    ]
    assert crossing == []


def test_function_level_imports_are_heavy_or_say_why(modules):
    assert unreasoned_lazy_imports(modules) == []


def test_no_module_is_over_400_lines(modules):
    assert {m.name: len(m.lines) for m in modules.values() if len(m.lines) > MAX_LINES} == {}


def test_the_checks_catch_a_cycle_a_bare_lazy_import_and_a_heavy_chain(tmp_path):
    pkg = tmp_path / "train"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("from twowheel.train import b\n")
    (pkg / "b.py").write_text("def f():\n    from twowheel.train import a\n")
    (pkg / "c.py").write_text("import torch\n")
    (pkg / "d.py").write_text(
        "def f():\n    from twowheel.train import c\n\n\ndef g():\n    # lazy: a reason\n    import json\n"
    )
    mods = read_modules(tmp_path, ("train",))
    assert cycles(mods) == [["twowheel.train.a", "twowheel.train.b", "twowheel.train.a"]]
    assert heavy_modules(mods) == {"twowheel.train.c"}
    bare = [line.split(" ", 1)[1] for line in unreasoned_lazy_imports(mods)]
    assert bare == ["twowheel.train.a"]  # b's import of a is light and bare; d's are heavy or reasoned
