"""A task's primitive commands reach its environment in the form its action space takes (an
array for a Box, an index for a Discrete), and a lasting r-action goes on for the task's own
number of steps."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest

from teachrl.core import Atom, PredicateSet, RAction, RQConfig, RQLearner, predicate
from teachrl.core.demonstrations import Trace
from teachrl.errors import TaskLacks
from teachrl.session.evaluation import EvaluateConfig, evaluate
from teachrl.session.loop import LoopConfig, TeachingSession
from teachrl.session.primitives import PrimitiveForm
from teachrl.session.teleoperation import Teleoperation
from teachrl.session.training import LearnConfig, learn
from teachrl.tasks import register_task
from teachrl.tasks.base import BaseTask

LENGTH = 12


class Chain(gym.Env[np.ndarray, int]):
    """Cells 0..LENGTH-1 of a chain, a Discrete(2) action (0: back, 1: on), the goal at the end;
    it checks that every action it is given is an int."""

    action_space = gym.spaces.Discrete(2)
    observation_space = gym.spaces.Box(0.0, LENGTH, shape=(1,))

    def __init__(self) -> None:
        self.cell = 0
        self.taken: list[Any] = []
        self.steps = 0

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):  # type: ignore[no-untyped-def]
        super().reset(seed=seed)
        self.cell = int(self.np_random.integers(0, 3))
        self.steps = 0
        return np.array([float(self.cell)]), {}

    def step(self, action: int):  # type: ignore[no-untyped-def]
        assert type(action) is int, action
        self.taken.append(action)
        self.steps += 1
        self.cell = max(0, self.cell + (1 if action == 1 else -1))
        done = self.cell == LENGTH - 1
        reward = 10.0 if done else -1.0
        return np.array([float(self.cell)]), reward, done, self.steps >= 60, {"is_success": done}


@predicate("at", "Where")
def at(frame: dict[str, Any]) -> list[tuple[str, ...]]:
    return [("near" if frame["cell"] >= LENGTH - 3 else "far",)]


class ChainTask(BaseTask):
    """A user's task on a Discrete action space: ``instantiate`` returns the action's index."""

    name = "chain"
    predicates = PredicateSet([at])
    actions = (RAction.parse("move(back)"), RAction.parse("move(on)"))
    envs = {"sim": Chain}

    def frame(self, observation: Any, time: float) -> dict[str, Any]:
        return {"cell": int(observation[0]), "time": time}

    def abstract_action(self, frame: Any, command: Any) -> Atom | None:
        # as the README tells a user to read an index: a one-element array, from whichever
        # source (the loop's random tries, scripted or saved demonstrations)
        assert np.shape(command) == (1,), f"abstract_action given {command!r}"
        return self.actions[int(command[0])].atom

    def instantiate(self, atom: Atom, frame: Any, rng: np.random.Generator) -> Any:
        return 1 if atom.args == ("on",) else 0

    def task_reward(self, frame: Any, next_frame: Any) -> tuple[float, bool]:
        done = next_frame["cell"] == LENGTH - 1
        return (10.0 if done else -1.0), done

    def expert(self, frame: Any) -> Atom:
        return self.actions[1].atom


def test_a_task_on_a_discrete_action_space_learns_it() -> None:
    """Every command went to the env as float32 array (gymnasium's Discrete refuses one): a
    task on classic control could not learn at all."""
    register_task("chain", ChainTask)
    result = learn(LearnConfig(task="chain", env="sim", condition="rl", demos=0, episodes=30))
    assert result.episodes and all(e.steps > 0 for e in result.episodes)
    score = evaluate(
        result.learner.table, result.task, EvaluateConfig(env="sim", episodes=20, seed=7)
    )
    assert score.success >= 0.95
    # Learned, not a tie broken its way: with nothing learned every Q is 0, and the r-action
    # entered first, move(on), is right in every cell of this chain.
    table = result.learner.table
    back, on = ChainTask.actions
    assert sorted(map(str, table.states())) == ["at(far)", "at(near)"]
    for state in table.states():
        assert table.q(state, on) > table.q(state, back) + 1.0, state


def test_abstract_action_is_given_an_index_in_one_form_from_every_source() -> None:
    """The loop's random tries gave it an int and scripted demonstrations a 0-d array, where
    the README (and a saved dataset) say a one-element array: a task written from the README
    stopped with a traceback."""

    class Shown(ChainTask):
        def demonstrate(self, env: Any, count: int, rng: np.random.Generator) -> list[Trace]:
            # a user's demonstrator keeps the index its env took, an int
            traces = []
            for _ in range(count):
                obs, _ = env.reset(seed=int(rng.integers(100)))
                frames, actions = [self.frame(obs, 0.0)], []
                while frames[-1]["cell"] < LENGTH - 1:
                    obs, *_ = env.step(1)
                    frames.append(self.frame(obs, 0.04 * len(frames)))
                    actions.append(1)
                traces.append(Trace(frames, actions, [f["time"] for f in frames]))
            return traces

    register_task("chain", Shown)
    made = learn(LearnConfig(task="chain", env="sim", condition="hd-rl", demos=2, episodes=5))
    register_task("chain", ChainTask)
    assert made.episodes and made.learner.table.states()
    random = learn(LearnConfig(task="chain", env="sim", condition="rl", demos=0, episodes=5))
    assert any(e.steps > 0 for e in random.episodes)


def test_a_discrete_command_is_an_index_and_anything_else_is_refused() -> None:
    form = PrimitiveForm("chain", gym.spaces.Discrete(3, start=1))
    assert [form.to_env(c, "instantiate's") for c in (1, np.int64(2), np.array([3.0]))] == [1, 2, 3]
    for wrong in (0, 4, 1.5, True, np.array([1, 2]), "1"):
        with pytest.raises(TaskLacks, match="takes one action index, an int from 1 to 3"):
            form.to_env(wrong, "instantiate's")
    assert form.recorded(np.int64(2)).tolist() == [2.0]  # a dataset keeps a 1-array
    box = PrimitiveForm("pick", gym.spaces.Box(-1, 1, shape=(4,)))
    out = box.to_env(np.zeros(4), "instantiate's")
    assert out.dtype == np.float32 and out.shape == (4,)
    with pytest.raises(
        TaskLacks, match=r"instantiate's is 1.0, where the environment takes an arr"
    ):
        box.to_env(1.0, "instantiate's")


def test_a_demonstration_by_keys_on_a_discrete_space_keeps_its_indices() -> None:
    task = ChainTask()
    env = Chain()
    demo = Teleoperation(task, env, np.random.default_rng(0), seed=0, period=0.1)
    demo.step(Atom("move", ("on",)))
    demo.step(Atom("move", ("back",)))
    assert env.taken == [1, 0]
    assert [a.tolist() for a in demo.actions] == [[1.0], [0.0]]


@pytest.mark.parametrize(("own", "override", "expected"), [(5, None, 5), (3, None, 3), (3, 2, 2)])
def test_a_lasting_r_action_goes_on_for_the_tasks_own_steps(
    own: int, override: int | None, expected: int
) -> None:
    """The limit was LoopConfig's 5 for every task, a figure of pick-and-place's."""
    task = ChainTask()
    task.raction_steps = own
    learner = RQLearner(RQConfig(epsilon=0.0, explore_new=0.0))
    steps: list[int] = []
    learn_one = learner.learn
    learner.learn = lambda t, w=1.0: (steps.append(t.steps), learn_one(t, w))[1]  # type: ignore[method-assign]
    loop = LoopConfig(ask_when_unknown=False, max_raction_steps=override)
    session = TeachingSession(task, Chain(), learner, np.random.default_rng(0), None, loop)
    session.begin(seed=0)
    here = session.rstate
    learner.table.set(here, RAction.parse("move(on)"), 5.0)  # far: on, for 7 steps or more
    learner.table.set(here, RAction.parse("move(back)"), 0.0)
    while not session.done and session.rstate == here:
        session.step()
    assert steps and max(steps) == expected
