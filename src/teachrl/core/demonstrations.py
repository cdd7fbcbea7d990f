"""Demonstrations: traces of frames turned into relational tried episodes (Algorithm 1).

A :class:`Trace` is what a demonstration records: low-level frames, the actuator command taken
in each, and timestamps. :func:`tried_episodes` turns each frame into its r-state and each command
into its r-action with the task's :class:`Abstraction`, giving the r-state/r-action pairs that seed
rQ-learning.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar, Protocol

import numpy as np

from teachrl.core.predicates import Frame, PredicateSet, TaskDefinitionError
from teachrl.core.relational import Atom, RAction, RState, Transition


@dataclass
class Trace:
    """One demonstration: ``frames[i]`` was seen at ``times[i]``; ``actions[i]`` was taken in it.

    ``frames`` has one more element than ``actions``: the frame the last action led to.
    """

    frames: list[Frame]
    actions: list[np.ndarray]
    times: list[float]
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if len(self.frames) != len(self.actions) + 1:
            raise ValueError(
                f"a trace needs one more frame than actions: {len(self.frames)} frames, "
                f"{len(self.actions)} actions"
            )
        if len(self.times) != len(self.frames):
            raise ValueError("a trace needs one timestamp per frame")

    def __len__(self) -> int:
        return len(self.actions)

    @property
    def duration(self) -> float:
        """Seconds from the first frame to the last."""
        return float(self.times[-1] - self.times[0]) if self.times else 0.0


@dataclass(frozen=True)
class TrackedMotion:
    """A person's demonstration as a tracker recorded it (motion capture), before a task turns it
    into a :class:`Trace` (``Task.from_mocap``)."""

    times: np.ndarray
    """Seconds, increasing, one per frame."""
    points: dict[str, np.ndarray]
    """Each tracked point's positions (n x 3, metres in the robot's frame)."""
    flags: dict[str, np.ndarray]
    """The optional 0/1 columns present in the recording (n booleans each)."""
    meta: dict[str, Any] = field(default_factory=dict)
    """Where it came from (the file's name, ...), kept in the trace's meta."""


class Abstraction(Protocol):
    """What a task provides to abstract frames and commands (its user-defined predicates)."""

    predicates: PredicateSet

    def abstract_action(self, frame: Frame, command: np.ndarray) -> Atom | None:
        """The action atom a primitive command stands for in ``frame``, or None for no motion."""
        ...

    def task_reward(self, frame: Frame, next_frame: Frame) -> tuple[float, bool]:
        """R_task of the step from ``frame`` to ``next_frame`` and whether the episode ends."""
        ...

    def preconditions(self, atom: Atom, state: RState) -> RState:
        """The atoms of ``state`` that the action ``atom`` depends on (its r-action's "If")."""
        ...


def step_reward(abstraction: Abstraction, frame: Frame, next_frame: Frame) -> tuple[float, bool]:
    """The task's R_task of a step and whether it ended the episode, or a
    :class:`TaskDefinitionError` when its ``task_reward`` returns no such pair."""
    result = abstraction.task_reward(frame, next_frame)
    try:
        reward, done = result
        return float(reward), bool(done)
    except (TypeError, ValueError):
        raise TaskDefinitionError(
            f"the task's task_reward returned {result!r}; return a pair (reward, done), "
            "e.g. (-1.0, False)"
        ) from None


def command_atom(abstraction: Abstraction, frame: Frame, command: Any) -> Atom | None:
    """``abstraction.abstract_action`` of a primitive command, given in the one form every
    caller gives it: an array, a ``Discrete`` index as a one-element array (an int from the
    loop's random tries, a 0-d array from a demonstrator, as a saved dataset keeps it)."""
    return abstraction.abstract_action(frame, np.atleast_1d(np.asarray(command)))


def tried_episode(trace: Trace, abstraction: Abstraction, gamma: float = 0.98) -> list[Transition]:
    """Algorithm 1 for one trace: the r-state/r-action pairs as a tried episode.

    Frames with no motion are skipped, and consecutive frames that repeat the same r-state and
    r-action are merged into one r-step (as the robot's own r-actions last until the r-state
    changes), so a trace sampled at 30 Hz and one sampled at each decision give the same episode;
    a merged r-step's reward is the discounted sum of its frames' rewards.
    """
    states = [abstraction.predicates.rstate(f) for f in trace.frames]
    pairs: list[tuple[int, Atom]] = []  # (frame index, action atom) of each kept decision
    for i, command in enumerate(trace.actions):
        atom = command_atom(abstraction, trace.frames[i], command)
        if atom is None:
            continue
        if pairs and pairs[-1][1] == atom and states[pairs[-1][0]] == states[i]:
            continue  # same decision continued
        pairs.append((i, atom))
    transitions: list[Transition] = []
    for n, (i, atom) in enumerate(pairs):
        end = pairs[n + 1][0] if n + 1 < len(pairs) else len(trace.actions)
        reward, terminal = 0.0, False
        for k, j in enumerate(range(i, end)):
            r, done = step_reward(abstraction, trace.frames[j], trace.frames[j + 1])
            reward += gamma**k * r
            if done:  # the episode ended inside this r-step (goal reached, or failed)
                terminal, end = True, j + 1
                break
        s = states[i]
        action = RAction(atom, abstraction.preconditions(atom, s))
        transitions.append(Transition(s, action, reward, states[end], terminal, steps=end - i))
        if terminal:
            break
    return transitions


def tried_episodes(
    traces: Iterable[Trace], abstraction: Abstraction, gamma: float = 0.98
) -> list[list[Transition]]:
    """Algorithm 1: every demonstration as a tried episode."""
    return [tried_episode(t, abstraction, gamma) for t in traces]


def shown_pairs(episodes: Sequence[Sequence[Transition]]) -> dict[RState, set[RAction]]:
    """The r-actions that people showed in each r-state."""
    shown: dict[RState, set[RAction]] = {}
    for ep in episodes:
        for t in ep:
            shown.setdefault(t.rstate, set()).add(t.raction)
    return shown


def demonstrations(
    once: Callable[[str], tuple[Trace, bool]],
    count: int,
    strategies: Sequence[str],
    tries: int,
    rng: np.random.Generator,
) -> list[Trace]:
    """``count`` demonstrations by a scripted demonstrator: each draws a strategy at random and
    is tried up to ``tries`` times (``once(strategy)`` -> (trace, succeeded)); the last try is
    kept even when it failed, as a person's failed demonstration would be."""
    traces = []
    for _ in range(count):
        strategy = strategies[int(rng.integers(len(strategies)))]
        for attempt in range(tries):
            trace, ok = once(strategy)
            if ok or attempt == tries - 1:
                traces.append(trace)
                break
    return traces


@dataclass(frozen=True)
class DemonstratorConfig:
    """How a scripted non-expert demonstrates: the settings every task's noisy demonstrator
    shares. A task subclasses it to name its strategies (``known``) and its own defaults."""

    known: ClassVar[tuple[str, ...]] = ()
    """The task's demonstration strategies."""

    mistake: float = 0.12
    """Probability that a step takes a random r-action instead of the right one."""
    hesitation: float = 0.05
    """Probability that a step holds still (a frame with no motion)."""
    magnitude_noise: float = 0.35
    """Relative spread of a command's size around what the r-action would do."""
    strategies: tuple[str, ...] = ()
    """Strategies to pick from, one per demonstration (empty: all of ``known``)."""
    max_steps: int = 150
    """Give up a demonstration after this many steps."""
    tries: int = 3
    """Attempts per demonstration before keeping a failed one."""

    def __post_init__(self) -> None:
        for name in ("mistake", "hesitation"):
            if not 0 <= getattr(self, name) < 1:
                raise ValueError(f"{name} must be in [0, 1)")
        if not self.strategies:
            object.__setattr__(self, "strategies", self.known)
        bad = set(self.strategies) - set(self.known)
        if bad or not self.strategies:
            raise ValueError(f"strategies must be among {self.known}, got {self.strategies}")
