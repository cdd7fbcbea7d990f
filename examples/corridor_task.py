"""A complete new task in a few lines: a robot in a corridor must stop at the charging dock.

This is the example of the README's "Define a new task". The low-level reading is the robot's
position and the dock's; the user-defined predicates say on which side the dock is and how far
(``dock(Side)``, ``dist(Qual)``); the r-actions are ``move(left)`` and ``move(right)``, whose
step length depends on the distance, and ``dock``, which ends the episode. Run it:

    .venv/bin/python examples/corridor_task.py
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from teachrl.core import Atom, PredicateSet, RAction, RQConfig, RQLearner, predicate
from teachrl.session.loop import LoopConfig, TeachingSession
from teachrl.session.training import LearnConfig, LearnResult, learn
from teachrl.tasks import get_task, make_env, register_task
from teachrl.tasks.base import BaseTask


class CorridorEnv(gym.Env[np.ndarray, np.ndarray]):
    """A robot at x in [0, 10] and a dock somewhere; the action is a signed step, or dock."""

    metadata = {"render_fps": 10}

    def __init__(self) -> None:
        self.observation_space = gym.spaces.Box(0.0, 10.0, shape=(2,), dtype=np.float64)
        self.action_space = gym.spaces.Box(-2.0, 2.0, shape=(2,), dtype=np.float64)
        self._x = self._dock = 0.0
        self._t = 0

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):  # type: ignore[no-untyped-def]
        super().reset(seed=seed)
        self._x, self._dock = self.np_random.uniform(0, 10, size=2)
        self._t = 0
        return np.array([self._x, self._dock]), {}

    def step(self, action: np.ndarray):  # type: ignore[no-untyped-def]
        self._t += 1
        if action[1] > 0:  # dock: success when close enough
            success = abs(self._x - self._dock) < 0.3
            return (
                np.array([self._x, self._dock]),
                (100.0 if success else -10.0),
                True,
                False,
                {"is_success": success},
            )
        self._x = float(np.clip(self._x + action[0], 0, 10))
        return np.array([self._x, self._dock]), -1.0, False, self._t >= 60, {"is_success": False}


# --- the user-defined predicates: a few lines ---------------------------------------------------
@predicate("dock", "Side")
def dock_side(frame):  # type: ignore[no-untyped-def]
    gap = frame["dock"] - frame["x"]
    return [] if abs(gap) < 0.3 else [("left" if gap < 0 else "right",)]


@predicate("dist", "Qual")
def dist(frame):  # type: ignore[no-untyped-def]
    gap = abs(frame["dock"] - frame["x"])
    return [("here" if gap < 0.3 else "near" if gap < 1.5 else "far",)]


STEP = {"far": 1.5, "near": 0.4, "here": 0.1}


class CorridorTask(BaseTask):
    """Stop at the dock."""

    name = "corridor"
    predicates = PredicateSet([dock_side, dist])
    actions = tuple(RAction.parse(t) for t in ("move(left)", "move(right)", "dock"))
    envs = {"sim": CorridorEnv}

    def frame(self, observation: Any, time: float) -> dict[str, Any]:
        return {"x": float(observation[0]), "dock": float(observation[1]), "time": time}

    def abstract_action(self, frame: dict[str, Any], command: np.ndarray) -> Atom | None:
        if command[1] > 0:
            return Atom("dock")
        if abs(command[0]) < 1e-6:
            return None
        return Atom("move", ("right" if command[0] > 0 else "left",))

    def instantiate(
        self, atom: Atom, frame: dict[str, Any], rng: np.random.Generator
    ) -> np.ndarray:
        if atom.name == "dock":
            return np.array([0.0, 1.0])
        qual = self.predicates.rstate(frame).value("dist") or "far"
        sign = 1.0 if atom.args == ("right",) else -1.0
        return np.array([sign * STEP[qual] * rng.uniform(0.8, 1.2), -1.0])

    def task_reward(self, frame: dict[str, Any], next_frame: dict[str, Any]) -> tuple[float, bool]:
        return -1.0, False


# --- registered like the shipped tasks: learn() and every command then accept it by name --------
register_task("corridor", CorridorTask)


def main(episodes: int = 300, seed: int = 0) -> float:
    """Learn the corridor task with rQ-learning from scratch, driving the teaching loop directly;
    return the greedy success rate on 100 new corridors."""
    task = get_task("corridor")
    env = make_env(task, "sim")
    learner = RQLearner(RQConfig(epsilon=0.3, epsilon_decay=0.99))
    rng = np.random.default_rng(seed)
    session = TeachingSession(task, env, learner, rng, config=LoopConfig())
    for _ in range(episodes):
        session.run_episode()
    wins = sum(
        session.run_episode(seed=10_000 + i, learn=False, greedy=True).success for i in range(100)
    )
    for rule in learner.table.rules()[:6]:
        print(rule)
    print(f"greedy success on 100 new corridors: {wins}%")
    return wins / 100


def learn_by_name(episodes: int = 20, seed: int = 0) -> LearnResult:
    """The same task through ``learn()``, by its registered name (as ``teachrl learn --task``)."""
    return learn(LearnConfig(task="corridor", condition="rl", episodes=episodes, seed=seed))


if __name__ == "__main__":
    main()
