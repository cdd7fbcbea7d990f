"""Teachers: every source of human input (simulated, keyboard, speech, web) behind one protocol.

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

TEACHERS: dict[str, TeacherFactory] = {}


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
