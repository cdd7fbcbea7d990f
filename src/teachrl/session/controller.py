"""A learned policy as a controller for a loop you run yourself: ``act(obs)`` gives the action.

``teachrl evaluate`` and the benchmarks run a policy through the teaching loop, which steps the
environment itself. On a robot of your own, or inside another framework's loop, the caller
steps the environment; :class:`Controller` is that same loop turned round: it is handed each
observation and answers with the environment's action. It acts as ``evaluate`` does (the
greedy policy, applicable r-actions only, the generalized rule in an r-state never seen, an
r-action that lasts until its r-state changes, the escapes), because it *is* the loop, with the
caller in the place of ``env.step``: from the same random generator (the primitives' noise) it
sends exactly the actions the loop sends::

    import gymnasium as gym
    import teachrl.tasks  # registers the env ids
    from teachrl.session.controller import Controller

    env = gym.make("teachrl/PickPlaceKinematic-v0")
    robot = Controller.load("p.json", env)
    obs, info = env.reset(seed=1)
    robot.reset(obs)
    done = False
    while not done:
        obs, reward, terminated, truncated, info = env.step(robot.act(obs, info))
        done = terminated or truncated

It learns nothing and asks no one: teaching goes through ``teachrl teach``, ``learn`` or the
console.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from teachrl.core.qtable import QTable
from teachrl.core.relational import RAction, RState
from teachrl.core.rq import RQConfig
from teachrl.session.conditions import make_learner, policy_learner
from teachrl.session.loop import LoopConfig, Motion, TeachingSession
from teachrl.storage.policies import check_table, load_policy_file
from teachrl.tasks import Task


class Controller:
    """The greedy policy of a Q-table, acting on observations the caller's environment gives.

    ``env`` is only read, never stepped or reset: its action space says what form an action
    takes (an array, or an index), and its control period how much time a step stands for.
    """

    def __init__(
        self,
        task: Task,
        table: QTable,
        env: Any,
        learner: str = "rq",
        seed: int = 0,
        config: LoopConfig | None = None,
    ) -> None:
        """
        Args:
            task: the task the table was learned for.
            table: the learned Q-table (``load_policy``'s, or a run's).
            env: the environment the caller steps (read for its action space and period).
            learner: whose greedy choice acts (``rq``; ``tamer`` or ``coach`` for their tables).
            seed: seeds the primitives' instantiation (the noise of an r-action's motion).
            config: the loop's settings; by default ``evaluate``'s: greedy, asking no one.

        Raises:
            UserError: for a table of another task.
        """
        check_table(table, task, "the controller's policy")
        self.task = task
        learner_ = make_learner(learner, RQConfig(epsilon=0.0, explore_new=0.0), table)
        self._session = TeachingSession(
            task,
            env,
            learner_,
            np.random.default_rng(seed),
            None,
            config or LoopConfig(ask_when_unknown=False),
        )
        self._motion: Motion | None = None

    @classmethod
    def load(cls, path: str | Path, env: Any, seed: int = 0) -> Controller:
        """The controller of a policy file (``teachrl learn --out``), acting with the learner
        that made it (a TAMER policy breaks ties as TAMER does).

        Raises:
            UserError: for a file that is no policy, or one of a task this teachrl lacks.
        """
        task, table, meta = load_policy_file(path)
        return cls(task, table, env, learner=policy_learner(meta), seed=seed)

    def reset(self, obs: Any) -> None:
        """Start an episode from the observation the environment's ``reset`` returned."""
        self._session.begin_from(obs, learn=False, greedy=True)
        self._motion = None

    def act(self, obs: Any, info: dict[str, Any] | None = None) -> Any:
        """The action to take on ``obs``, the environment's latest observation (after
        :meth:`reset`, the one it returned; after that, each ``step``'s). ``info`` is the
        step's info, when the environment reports ``robot_time`` there.

        Raises:
            RuntimeError: before :meth:`reset`.
        """
        if self._session.done:  # no episode begun (the caller's env ends its own episodes)
            raise RuntimeError("call reset(obs) with the environment's first observation first")
        if self._motion is not None:
            self._session.moved(self._motion, obs, 0.0, False, False, info or {})
        motion = self._session.decide()
        # Without a teacher nothing says "stop", so decide() always gives a motion.
        assert isinstance(motion, Motion)
        self._motion = motion
        return motion.action

    @property
    def rstate(self) -> RState:
        """The r-state of the latest observation."""
        return self._session.rstate

    @property
    def raction(self) -> RAction | None:
        """The r-action the last :meth:`act` carries out (None before the first)."""
        return self._motion.raction if self._motion is not None else None

    @property
    def how(self) -> str:
        """Why the last :meth:`act` took its r-action: greedy, rule, blend or random."""
        return self._motion.how if self._motion is not None else ""
