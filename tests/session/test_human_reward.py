"""TAMER and COACH in the teaching loop: they learn a task from a teacher's judgements and
commands (as action advice), never ask, and learn nothing from the task's reward."""

from __future__ import annotations

import dataclasses
import importlib.util
from pathlib import Path
from types import ModuleType

import pytest

from teachrl.errors import UserError
from teachrl.session.conditions import get_condition
from teachrl.session.evaluation import EvaluateConfig, evaluate
from teachrl.session.training import LearnConfig, learn
from teachrl.tasks import register_task


def chain() -> ModuleType:
    """The Discrete chain of ``test_primitives.py`` (its expert always moves on)."""
    path = Path(__file__).with_name("test_primitives.py")
    spec = importlib.util.spec_from_file_location("chain_for_human_reward", path)
    assert spec and spec.loader
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    register_task("chain", module.ChainTask)
    return module


JUDGEMENTS_ONLY = {"command_share": 0.0, "misrecognition": 0.0, "half_life": 1000.0}


@pytest.mark.parametrize("condition", ["tamer", "coach"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_they_learn_the_chain_from_the_teachers_judgements(condition: str, seed: int) -> None:
    chain()
    result = learn(
        LearnConfig(
            task="chain",
            env="sim",
            condition=condition,
            episodes=20,
            seed=seed,
            teacher_options=JUDGEMENTS_ONLY,
        )
    )
    assert not any(e.interventions.get("asked") for e in result.episodes)  # no questions
    assert sum(e.interventions.get("qualifier", 0) for e in result.episodes) > 0
    score = evaluate(
        result.learner.table,
        result.task,
        EvaluateConfig(env="sim", episodes=20, seed=100 + seed, learner=condition),
    )
    assert score.success >= 0.95


CHAIN_WORDS = """
[[entry]]
phrase = "good"
kind = "qualifier"
reward = 10

[[entry]]
phrase = "bad"
kind = "qualifier"
reward = -10

[[entry]]
phrase = "go on"
kind = "command"
command = "move(on)"

[[entry]]
phrase = "go back"
kind = "command"
command = "move(back)"
"""


def advised_chain(tmp_path: Path) -> str:
    """The chain with words for both its moves (the shipped vocabulary has none for "on")."""
    module = chain()
    words = tmp_path / "chain.toml"
    words.write_text(CHAIN_WORDS)

    class WordedChain(module.ChainTask):  # type: ignore[name-defined,misc]
        name = "worded-chain"
        vocabulary = words

    register_task("worded-chain", WordedChain)
    return "worded-chain"


@pytest.mark.parametrize("condition", ["tamer", "coach"])
def test_a_command_teaches_them_as_advice_and_the_task_reward_nothing(
    condition: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Commands alone (no judgement; the task's reward ignored): with action advice they learn
    the chain from them; without it, the same run leaves every value at 0."""
    commands_only = {**JUDGEMENTS_ONLY, "command_share": 1.0}
    config = LearnConfig(
        task=advised_chain(tmp_path),
        env="sim",
        condition=condition,
        episodes=10,
        seed=0,
        teacher_options=commands_only,
    )
    result = learn(config)
    assert sum(e.interventions.get("command", 0) for e in result.episodes) > 0
    assert sum(e.interventions.get("qualifier", 0) for e in result.episodes) == 0
    score = evaluate(
        result.learner.table,
        result.task,
        EvaluateConfig(env="sim", episodes=20, seed=100, learner=condition),
    )
    assert score.success >= 0.95
    monkeypatch.setattr(type(result.learner), "advice", 0.0)  # a command only moves the robot
    table = learn(config).learner.table
    values = [v for s in table.states() for v in table.row(s).values()]
    assert values and all(v == 0.0 for v in values)
    rq = learn(dataclasses.replace(config, condition="rl-fb")).learner.table  # rQ-learning
    assert any(v != 0.0 for s in rq.states() for v in rq.row(s).values())


def test_the_conditions_name_their_learners_and_a_test_refuses_an_unknown_one() -> None:
    assert get_condition("tamer").learner == "tamer" and get_condition("rl-fb").learner == "rq"
    assert not get_condition("coach").demonstrations and get_condition("coach").feedback
    with pytest.raises(UserError, match="unknown learner 'tamr'; choose from rq, tamer, coach"):
        EvaluateConfig(learner="tamr")


def test_a_saved_policy_is_tested_with_its_conditions_learner(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from typer.testing import CliRunner

    import teachrl.cli.learning as cli
    from teachrl.cli import app

    assert cli.policy_learner({"condition": "coach"}) == "coach"
    assert cli.policy_learner({"condition": "hd-rl"}) == "rq"
    assert cli.policy_learner({"condition": "teach"}) == "rq"  # a live session's policy
    assert cli.policy_learner({}) == "rq"
    # ``teachrl evaluate`` tests each saved policy with its own condition's learner.
    tested = []
    real = cli.evaluate_with_progress

    def spy(table, task, config, console, video=None):  # type: ignore[no-untyped-def]
        tested.append(config.learner)
        return real(table, task, config, console, video)

    monkeypatch.setattr(cli, "evaluate_with_progress", spy)
    for condition in ("coach", "hd-rl"):
        out = tmp_path / f"{condition}.json"
        learned = CliRunner().invoke(
            app,
            [
                *("learn", "--env", "kinematic", "--condition", condition, "--episodes", "1"),
                *("--no-record", "--out", str(out)),
            ],
        )
        assert learned.exit_code == 0, learned.output
        run = CliRunner().invoke(app, ["evaluate", "--policy", str(out), "--episodes", "1"])
        assert run.exit_code == 0, run.output
    assert tested == ["coach", "rq"]
