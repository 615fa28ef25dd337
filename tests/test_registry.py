"""train/config/registry.py: the one place that names the algorithms, the laws and the controller kinds;
envs/tasks/: the one place that names the tasks.

- no product module outside it branches on those names (==, !=, in, a match case, a dict keyed by
  them), read with ast: a branch there would be a second place a new algorithm must be added to;
- no product module outside envs/tasks/ branches on a task's name or lists two or more of them;
- every "module:attribute" it names is defined where it says, in the layer it belongs to (read
  with ast too, so nothing heavy is imported);
- the lists the other modules keep are derived from it.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from twowheel.envs import tasks
from twowheel.train.config import registry

ROOT = Path(__file__).resolve().parents[1]
FOLDERS = ("envs", "train", "scripts")  # the product; tests/ may name what it tests
REGISTRY = ROOT / "train" / "config" / "registry.py"
TASKS = ROOT / "envs" / "tasks"


def registered_names() -> set[str]:
    """The strings only the registry may compare against: algorithm names, their checkpoint formats,
    the controller and policy-file kinds, the laws' names."""
    algos = registry.ALGOS.values()
    return {
        *registry.ALGOS,
        *(a.checkpoint_format for a in algos),
        *registry.POLICY_KINDS,
        registry.LAW_KIND,
        registry.FILE_KIND,
        *registry.LAWS,
    }


def _named(node: ast.AST, names: set[str]) -> str | None:
    """The registered name a constant (or a tuple, list or set of constants) holds, or None."""
    if isinstance(node, ast.Constant) and isinstance(node.value, str) and node.value in names:
        return node.value
    if isinstance(node, ast.Tuple | ast.List | ast.Set):
        return next((found for e in node.elts if (found := _named(e, names))), None)
    return None


def _compared(node: ast.AST, names: set[str]) -> list[str]:
    """The names a comparison or a match case tests against."""
    if isinstance(node, ast.Compare):
        return [f for f in (_named(n, names) for n in [node.left, *node.comparators]) if f]
    if isinstance(node, ast.MatchValue):
        return [f for f in [_named(node.value, names)] if f]
    return []


def _listed(node: ast.AST, names: set[str]) -> list[str]:
    """The names a dict's keys, or a tuple's, list's or set's items, hold."""
    if isinstance(node, ast.Dict):
        return [f for f in (_named(k, names) for k in node.keys if k is not None) if f]
    if isinstance(node, ast.Tuple | ast.List | ast.Set):
        return [f for f in (_named(e, names) for e in node.elts) if f]
    return []


def _hits(path: Path, root: Path, found) -> list[str]:
    """`file:line name` of each name `found(node)` gives for the nodes of `path`."""
    tree = ast.parse(path.read_text(), str(path))
    return [f"{path.relative_to(root)}:{node.lineno} {f!r}" for node in ast.walk(tree) for f in found(node)]


def dispatches(path: Path, names: set[str], root: Path = ROOT) -> list[str]:
    """`file:line name` of each comparison, match case or dict key against one of `names` in `path`."""
    return _hits(path, root, lambda n: _listed(n, names) if isinstance(n, ast.Dict) else _compared(n, names))


def product_files(root: Path = ROOT) -> list[Path]:
    files = [p for folder in FOLDERS for p in sorted((root / folder).rglob("*.py"))]
    return [*files, *sorted(root.glob("*.py"))]


def test_no_module_outside_the_registry_branches_on_its_names():
    names = registered_names()
    hits = [h for p in product_files() if p != REGISTRY for h in dispatches(p, names)]
    assert hits == [], "dispatch through train/config/registry.py, not on these names:\n" + "\n".join(hits)


def test_the_scan_finds_each_kind_of_branch(tmp_path):
    source = tmp_path / "branches.py"
    source.write_text(
        "def f(cfg, kind, fmt):\n"
        "    if cfg.algo == 'brax_ppo':\n"  # the implicit-else branch the registry replaced
        "        return 1\n"
        "    if kind not in ('lqr', 'exported'):\n"
        "        return 2\n"
        "    match fmt:\n"
        "        case 'sb3-zip':\n"
        "            return 3\n"
        "    return {'lqr-raw': 4}.get(kind, 'brax_ppo is not a key here: a value')\n"
    )
    lines = [h.split(" ")[0].split(":")[1] for h in dispatches(source, registered_names(), tmp_path)]
    assert lines == ["2", "4", "7", "9"]
    (tmp_path / "clean.py").write_text("def g(s):\n    return s == 'mjx' or s in ('tilt', 'push')\n")
    assert dispatches(tmp_path / "clean.py", registered_names(), tmp_path) == []


def task_dispatches(path: Path, names: set[str], root: Path = ROOT) -> list[str]:
    """`file:line name` of each comparison or match case against a task name in `path`, and of each
    literal naming two or more of them (a dict's keys, a tuple, list or set): a second list of tasks.
    A dict key naming one is no list (the LQR's table has a "balance" column)."""

    def found(node: ast.AST) -> list[str]:
        listed = _listed(node, names)
        return [*_compared(node, names), *(listed if len(listed) > 1 else [])]

    return _hits(path, root, found)


def test_no_module_outside_envs_tasks_branches_on_or_lists_the_tasks():
    names = set(tasks.names())
    hits = [h for p in product_files() if TASKS not in p.parents for h in task_dispatches(p, names)]
    assert hits == [], (
        "dispatch through envs/tasks (Task fields, tasks.names()), not on task names:\n" + "\n".join(hits)
    )


def test_the_task_scan_finds_each_kind_of_branch_and_list(tmp_path):
    source = tmp_path / "branches.py"
    source.write_text(
        "TASKS = ('balance', 'drive')\n"
        "def f(cfg, name):\n"
        "    if cfg.task == 'drive':\n"
        "        return 1\n"
        "    match name:\n"
        "        case 'balance':\n"
        "            return 2\n"
        "    return {'balance': 3, 'drive': 4}[name]\n"
    )
    lines = [h.split(" ")[0].split(":")[1] for h in task_dispatches(source, {"balance", "drive"}, tmp_path)]
    assert lines == ["1", "1", "3", "6", "8", "8"]
    clean = "def g(m, cfg):\n    return m['balance'], {'balance': 1}, cfg.default_config('balance')\n"
    (tmp_path / "clean.py").write_text(clean)
    assert task_dispatches(tmp_path / "clean.py", {"balance", "drive"}, tmp_path) == []


def _defines(module: str, attr: str) -> bool:
    """Whether module's source (read, not imported) defines `attr` (a name, or Class.method) at its top."""
    path = ROOT / Path(*module.split(".")[1:]).with_suffix(".py")
    if not path.is_file():
        return False
    body = ast.parse(path.read_text()).body
    for part in attr.split("."):
        defs = {
            n.name: n for n in body if isinstance(n, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef)
        }
        if part not in defs:
            return False
        body = defs[part].body
    return True


REFERENCES = [
    *(
        (f"{a.name}.{key}", getattr(a, key), folder)
        for a in registry.ALGOS.values()
        for key, folder in (
            ("trainer", "twowheel.train.agents."),
            ("resume_check", "twowheel.train.agents."),
            ("memory", "twowheel.train.agents."),
            ("controller", "twowheel.train.controllers."),
        )
    ),
    *((f"{n}.law", law.law, "twowheel.train.laws.") for n, law in registry.LAWS.items()),
]


@pytest.mark.parametrize(("what", "ref", "layer"), REFERENCES, ids=[r[0] for r in REFERENCES])
def test_each_reference_is_defined_in_its_layer(what, ref, layer):
    module, _, attr = ref.partition(":")
    assert module.startswith(layer), f"{what}: {module} is not under {layer}"
    assert _defines(module, attr), f"{what}: {ref} names nothing defined there"
    if what.endswith(".controller"):  # the two constructors the controllers module calls
        assert _defines(module, f"{attr}.from_checkpoint") and _defines(module, f"{attr}.from_result")


def test_each_algorithm_is_complete():
    import dataclasses

    for name, a in registry.ALGOS.items():
        fields = {f.name for f in dataclasses.fields(a.schema)}
        assert a.length_key in fields and callable(a.schema.check), name
        assert a.sim in ("mjx", "mujoco"), name
        assert {"estimate_obs", "residual_scale", "in_loop_law"} <= fields, name  # laws/in_loop.py reads them
    assert len({a.checkpoint_format for a in registry.ALGOS.values()}) == len(registry.ALGOS)


def test_an_unknown_algorithm_is_an_error_naming_the_known_ones():
    with pytest.raises(ValueError, match=r"unknown algo 'ppo' \(known: brax_ppo, sb3_ppo\)"):
        registry.algo("ppo")


def test_the_other_lists_are_the_registrys():
    from twowheel.train import config, controllers
    from twowheel.train.laws.by_name import LAWS
    from twowheel.train.runs import policy_file

    assert tuple(LAWS) == controllers.CLASSICAL == tuple(registry.LAWS) == ("lqr", "lqr-planar", "lqr-raw")
    assert [LAWS[n].__name__ for n in LAWS] == [registry.LAWS[n].law.split(":")[1] for n in LAWS]
    assert config.IN_LOOP_LAWS == registry.IN_LOOP_LAWS == ("lqr-planar", "lqr")  # the default first
    assert config.ALGOS == tuple(registry.ALGOS)
    assert config.LENGTH_KEYS == ("train.num_timesteps", "train.total_timesteps")
    assert policy_file.KINDS == registry.POLICY_KINDS == ("brax_ppo", "sb3_ppo", "lqr")
