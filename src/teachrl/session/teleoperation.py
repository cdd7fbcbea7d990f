"""Demonstrating by teleoperation: a person's commands, one primitive step each, kept as a trace.

Both ``teachrl demos record`` (keys in a terminal) and the web console (buttons and keys) drive
the robot this way: each command r-action is instantiated in the current frame and stepped, and
the frames, primitive actions and times make a :class:`~teachrl.core.demonstrations.Trace`.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np

from teachrl.core.demonstrations import Trace
from teachrl.core.predicates import Frame
from teachrl.core.relational import Atom
from teachrl.core.vocabulary import MeaningKind
from teachrl.session.primitives import PrimitiveForm
from teachrl.tasks.base import Task, first_frame
from teachrl.teachers.protocol import FeedbackEvent


class Teleoperation:
    """One demonstration in progress on ``env`` (reset here with ``seed``).

    Args:
        task: the task (instantiates commands, reads frames).
        env: the environment demonstrated on.
        rng: for instantiating r-actions into primitives.
        seed: the reset seed of the task demonstrated.
        period: robot seconds per primitive step, where the env reports no time of its own.
        clock: the person's clock (wall seconds), which times how long they held the robot.
    """

    def __init__(
        self,
        task: Task,
        env: Any,
        rng: np.random.Generator,
        seed: int,
        period: float,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.task, self.env, self.rng, self.period = task, env, rng, period
        self._clock = clock
        self._primitives = PrimitiveForm(task.name, env.action_space)
        obs, _ = env.reset(seed=seed)
        self.frame: Frame = first_frame(task, obs)
        self.frames: list[Frame] = [self.frame]
        self.times: list[float] = [0.0]
        self.actions: list[np.ndarray] = []
        self.ended = False
        """The episode ended (success, failure or the step limit)."""
        self.success = False
        self._started = clock()

    @property
    def steps(self) -> int:
        """Primitive steps so far."""
        return len(self.actions)

    @property
    def time(self) -> float:
        """Robot seconds so far (of motion: a demonstration is timed at full speed)."""
        return self.times[-1]

    def step(self, atom: Atom) -> bool:
        """Execute the command ``atom`` as one primitive step; True when the episode ended."""
        command = self.task.instantiate(atom, self.frame, self.rng)
        obs, _, terminated, truncated, info = self.env.step(
            self._primitives.to_env(command, "instantiate's", atom)
        )
        # The env's own motion time when it reports one (on Fetch a primitive takes one to
        # several control periods), else one period a step: the loop's clock, and the
        # scripted demonstrations'.
        t = float(info["robot_time"]) if "robot_time" in info else self.time + self.period
        self.frame = self.task.frame(obs, t)
        self.frames.append(self.frame)
        self.actions.append(self._primitives.recorded(command))
        self.times.append(t)
        if terminated or truncated:
            self.ended = True
            self.success = bool(info.get("is_success", terminated))
        return self.ended

    def take(self, event: FeedbackEvent) -> str | None:
        """Act on one piece of feedback: a command is one step.

        Returns ``"step"``, ``"ended"`` (the step ended the episode), ``"stop"`` or ``"undo"``
        (the person's control words, for the caller to act on), or None for anything else (an
        unknown phrase, a qualifier)."""
        meaning = event.meaning
        if meaning is None:
            return None
        if meaning.kind is MeaningKind.CONTROL:
            return meaning.control
        if meaning.kind is not MeaningKind.COMMAND or meaning.command is None:
            return None
        return "ended" if self.step(meaning.command) else "step"

    def trace(self, end: str) -> Trace:
        """The demonstration so far; ``end`` says how it ended (``ended``, ``stopped``).

        Its meta keeps ``person_time``: the seconds from the reset to now on the person's clock,
        which the robot spent on this demonstration, standing while they decided included
        (:func:`teachrl.experiments.metrics.demonstrations_on_robot_clock`)."""
        person_time = round(self._clock() - self._started, 3)
        meta = {"success": self.success, "end": end, "person_time": person_time}
        return Trace(list(self.frames), list(self.actions), list(self.times), meta=meta)
