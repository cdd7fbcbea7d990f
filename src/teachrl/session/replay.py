"""Scoring policy snapshots without simulating what an earlier snapshot already did.

Every snapshot of a learning run is scored on the same held-out tasks
(:func:`teachrl.session.evaluation.score_snapshots`), and consecutive snapshots differ in a few
r-states only: on about half of the tasks the new policy sends exactly the actions the last one
sent. On an environment whose episode is a function of its reset seed and the actions sent
(MuJoCo, ir-sim), the simulator's answers to those actions are already known.
:class:`ReplayEnv` keeps every episode it simulated as a tree of actions per reset seed, answers
from the tree while the policy sends an action it holds, and at the first action it does not
hold resets the real environment, sends it the actions so far and goes on live. The policy
itself is never skipped: every decision is made again, so a replayed episode is the episode,
and the scores are those of simulating every episode (a test compares them).

Two things make it exact. The evaluation draws each task's primitive noise from a stream of its
own (:func:`teachrl.session.evaluation.task_rng`), so a task plays the same whatever the tasks
before it did; and only the environments a task declares deterministic
(:attr:`teachrl.tasks.base.Task.replayable`) are replayed.
"""

from __future__ import annotations

import copy
from typing import Any

import gymnasium as gym
import numpy as np


class _Node:
    """One answer of the environment: to a reset (the root) or to an action after it."""

    __slots__ = ("answer", "children")

    def __init__(self, answer: tuple[Any, ...]) -> None:
        self.answer = answer
        self.children: dict[bytes, _Node] = {}


def _key(action: Any) -> bytes:
    """An action's identity: its exact numbers, their type and shape."""
    a = np.asarray(action)
    return a.dtype.str.encode() + repr(a.shape).encode() + a.tobytes()


class ReplayEnv(gym.Wrapper[Any, Any, Any, Any]):
    """An environment that answers a seed and an action sequence it has seen from memory.

    Only for an environment whose episode is a function of the reset seed and the actions (the
    caller's responsibility: :attr:`Task.replayable`); every reset must give a seed. ``hits``
    and ``steps`` count the steps answered from memory and all steps."""

    def __init__(self, env: gym.Env[Any, Any]) -> None:
        super().__init__(env)
        self._roots: dict[int, _Node] = {}
        self._node: _Node | None = None
        self._seed = 0
        self._path: list[Any] = []
        self._live = False
        self.hits = 0
        self.steps = 0

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        if seed is None or options:
            raise ValueError("ReplayEnv replays seeded resets without options only")
        self._seed, self._path = seed, []
        root = self._roots.get(seed)
        if root is None:
            obs, info = self.env.reset(seed=seed)
            root = self._roots[seed] = _Node(copy.deepcopy((obs, info)))
            self._live = True
        else:
            self._live = False
        self._node = root
        obs, info = copy.deepcopy(root.answer)
        return obs, info

    def step(self, action: Any) -> tuple[Any, Any, bool, bool, dict[str, Any]]:
        assert self._node is not None, "step before reset"
        self.steps += 1
        key = _key(action)
        known = None if self._live else self._node.children.get(key)
        if known is not None:
            self.hits += 1
        else:
            if not self._live:  # a new branch: bring the real environment to this point
                self.env.reset(seed=self._seed)
                for earlier in self._path:
                    self.env.step(earlier)
                self._live = True
            answer = self.env.step(action)
            known = self._node.children.setdefault(key, _Node(copy.deepcopy(answer)))
        self._path.append(np.array(action, copy=True))
        self._node = known
        obs, reward, terminated, truncated, info = copy.deepcopy(known.answer)
        return obs, reward, terminated, truncated, info

    @property
    def hit_rate(self) -> float:
        """Share of the steps answered from memory."""
        return self.hits / self.steps if self.steps else 0.0
