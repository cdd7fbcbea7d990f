"""The README's example of a new task learns, so the example stays true."""

import importlib.util
from pathlib import Path


def test_corridor_task_learns_from_scratch() -> None:
    path = Path(__file__).parent.parent / "examples" / "corridor_task.py"
    spec = importlib.util.spec_from_file_location("corridor_task", path)
    assert spec and spec.loader
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert module.main(episodes=300, seed=0) >= 0.9


def test_corridor_task_is_registered_and_learn_accepts_it() -> None:
    path = Path(__file__).parent.parent / "examples" / "corridor_task.py"
    spec = importlib.util.spec_from_file_location("corridor_task_registry", path)
    assert spec and spec.loader
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    result = module.learn_by_name(episodes=10)
    assert isinstance(result.task, module.CorridorTask)
    assert len(result.episodes) == 10 and len(result.learner.table) > 0
