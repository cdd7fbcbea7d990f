"""Teachers: every source of human input (simulated, keyboard, speech, console) behind one protocol.

:data:`TEACHERS` maps a name to a factory ``(task, rng, options) -> FeedbackSource``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from teachrl.errors import UserError
from teachrl.tasks.base import Task
from teachrl.teachers.protocol import BaseFeedbackSource, FeedbackEvent, FeedbackSource, StepView

TeacherFactory = Callable[[Task, np.random.Generator, dict[str, Any]], FeedbackSource]


def _simulated(task: Task, rng: np.random.Generator, options: dict[str, Any]) -> FeedbackSource:
    from teachrl.teachers.simulated import make_simulated_teacher

    return make_simulated_teacher(task, rng, options)


def _keyboard(task: Task, rng: np.random.Generator, options: dict[str, Any]) -> FeedbackSource:
    from teachrl.teachers.keyboard import make_keyboard_teacher

    return make_keyboard_teacher(task, rng, options)


def _console(task: Task, rng: np.random.Generator, options: dict[str, Any]) -> FeedbackSource:
    from teachrl.teachers.console import make_console_teacher

    return make_console_teacher(task, rng, options)


TEACHERS: dict[str, TeacherFactory] = {
    "simulated": _simulated,
    "keyboard": _keyboard,
    "console": _console,
}


def make_teacher(
    name: str, task: Task, rng: np.random.Generator, options: dict[str, Any] | None = None
) -> FeedbackSource:
    """Build the teacher called ``name``."""
    try:
        factory = TEACHERS[name]
    except KeyError:
        known = ", ".join(TEACHERS) or "none installed"
        raise UserError(f"unknown teacher {name!r}; choose from {known}") from None
    return factory(task, rng, dict(options or {}))


__all__ = [
    "TEACHERS",
    "BaseFeedbackSource",
    "FeedbackEvent",
    "FeedbackSource",
    "StepView",
    "make_teacher",
]
