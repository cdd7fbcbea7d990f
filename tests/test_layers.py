"""The house rules, checked: imports run downwards only, and no file outside a task names it."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1] / "src" / "teachrl"
LAYERS = (
    "core",
    "tasks",
    "storage",
    "speech",
    "teachers",
    "session",
    "experiments",
    "console",
    "cli",
)
"""Bottom up: a module may import from its own layer and those before it (docs/architecture.md)."""


def _imports(path: Path) -> list[tuple[int, str]]:
    """The teachrl modules the file at ``path`` imports, by line."""
    package = ["teachrl", *path.relative_to(ROOT).parts[:-1]]
    return _imports_in(path.read_text(encoding="utf-8"), package)


def _imports_in(source: str, package: list[str]) -> list[tuple[int, str]]:
    """The teachrl modules ``source``, a module of ``package``, imports; relative imports are
    resolved, so that none climbs the layers unseen."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.ImportFrom):
            # Each name imported counts as the module's own: `from teachrl import cli` imports
            # teachrl.cli, `from teachrl.tasks import pickplace` a task (a symbol's extra part,
            # teachrl.core.rq.RQConfig, changes neither its layer nor its task).
            base = node.module or ""
            if node.level:  # from .x import y, from .. import z
                package_part = ".".join(package[: len(package) - (node.level - 1)])
                base = f"{package_part}.{base}" if base else package_part
            names = [f"{base}.{a.name}" for a in node.names]
        elif isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        else:
            continue
        found += [(node.lineno, n) for n in names if n == "teachrl" or n.startswith("teachrl.")]
    return found


def _modules() -> list[tuple[str, Path]]:
    out = []
    for path in sorted(ROOT.rglob("*.py")):
        parts = path.relative_to(ROOT).parts
        if len(parts) > 1 and parts[0] in LAYERS:
            out.append((parts[0], path))
    return out


def test_relative_imports_are_resolved() -> None:
    source = "from ..session import loop\nfrom .rq import RQConfig\nfrom . import qtable\n"
    found = [name for _, name in _imports_in(source, ["teachrl", "core"])]
    assert found == ["teachrl.session.loop", "teachrl.core.rq.RQConfig", "teachrl.core.qtable"]
    # A layer imported by name from the package is that layer, as a task is that task.
    source = "from teachrl import cli, errors\nfrom teachrl.tasks import pickplace\n"
    found = [name for _, name in _imports_in(source, ["teachrl", "core"])]
    assert found == ["teachrl.cli", "teachrl.errors", "teachrl.tasks.pickplace"]


def test_every_layer_is_known() -> None:
    packages = {p.name for p in ROOT.iterdir() if p.is_dir() and (p / "__init__.py").exists()}
    assert packages - {"data"} <= set(LAYERS)


@pytest.mark.parametrize("layer", LAYERS)
def test_imports_run_downwards_only(layer: str) -> None:
    rank = {name: i for i, name in enumerate(LAYERS)}
    upward = []
    for own, path in _modules():
        if own != layer:
            continue
        for line, name in _imports(path):
            target = name.split(".")[1] if "." in name else None
            if target in rank and rank[target] > rank[layer]:
                upward.append(f"{path.relative_to(ROOT)}:{line} imports {name}")
    assert not upward, "\n".join(upward)


def test_no_file_outside_a_task_names_it() -> None:
    tasks = {p.name for p in (ROOT / "tasks").iterdir() if (p / "__init__.py").exists()}
    named = []
    for _layer, path in _modules():
        rel = path.relative_to(ROOT)
        if rel == Path("tasks/__init__.py"):  # the task registry lists them
            continue
        for line, name in _imports(path):
            parts = name.split(".")
            inside = rel.parts[:2] == ("tasks", parts[2]) if len(parts) > 2 else True
            names_a_task = len(parts) > 2 and parts[1] == "tasks" and parts[2] in tasks
            if names_a_task and not inside:
                named.append(f"{rel}:{line} imports {name}")
    assert not named, "\n".join(named)


def test_the_modules_beside_the_layers_import_none() -> None:
    """``errors``, ``stopping`` and ``lifeline`` may be imported by every layer, so they import
    no layer themselves (``lifeline`` must stay light: a spawned worker imports it first).
    ``__main__`` is the command's entry: it loads ``cli`` and nothing before it."""
    beside = sorted(p for p in ROOT.glob("*.py") if p.name not in ("__init__.py", "__main__.py"))
    assert {p.stem for p in beside} >= {"errors", "stopping", "lifeline"}
    found = [
        f"{path.name}:{line} imports {name}"
        for path in beside
        for line, name in _imports(path)
        if name.split(".")[1] in LAYERS
    ]
    assert not found, "\n".join(found)
    entry = [name for _, name in _imports(ROOT / "__main__.py")]
    assert entry == ["teachrl.cli.main"], entry
