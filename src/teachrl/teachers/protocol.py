"""The feedback-source protocol that every teacher implements.

The learner never knows who is speaking: a simulated teacher, a keyboard, a microphone or a web
page all hand the session :class:`FeedbackEvent` objects through :meth:`FeedbackSource.poll`, and
answer :meth:`FeedbackSource.ask` when the robot meets an r-state it has never seen.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from types import TracebackType
from typing import Any, Protocol, runtime_checkable

from teachrl.core.predicates import Frame
from teachrl.core.relational import Atom, RAction, RState
from teachrl.core.vocabulary import Meaning

TEACHING_SPEED = 0.25
"""Robot seconds per wall second while a person watches and teaches (``teachrl teach --speed``).

The simulated arms move a primitive (up to 5 cm) in one 0.04 s control period, far faster than
a person can follow; teaching runs them at a quarter of real time, and a person's reaction time,
speaking rate and credit window (all in wall seconds) are scaled by it."""


@dataclass(frozen=True)
class FeedbackEvent:
    """One intervention by the teacher.

    Attributes:
        time: robot time (seconds since the session's episode start) when it was given.
        text: the raw text: what was typed, clicked or heard.
        meaning: its vocabulary meaning, or None when the text is not in the vocabulary.
        source: who gave it (``simulated``, ``keyboard``, ``speech``, ``web``).
        confidence: the recognizer's confidence in ``text`` (1.0 for typed input).
        intensity: how strongly it was meant (loud or urgent speech > 1, mumbled < 1); scales a
            qualifier's reward within the configured bounds.
        extra: anything else worth recording (loudness, n-best list, ...).
    """

    time: float
    text: str
    meaning: Meaning | None
    source: str
    confidence: float = 1.0
    intensity: float = 1.0
    extra: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class StepView:
    """What a teacher can see of the robot at one step."""

    episode: int
    step: int
    time: float
    frame: Frame
    rstate: RState
    raction: RAction | None
    reward: float


@runtime_checkable
class FeedbackSource(Protocol):
    """A source of human input: open it, poll it every step, ask it for help, close it."""

    name: str

    def open(self) -> None:
        """Acquire the device (microphone, terminal, socket)."""

    def close(self) -> None:
        """Release the device."""

    def poll(self, view: StepView) -> list[FeedbackEvent]:
        """Events given since the last poll; never blocks."""
        ...

    def ask(self, view: StepView, options: list[Atom]) -> Atom | None:
        """The action to take in an r-state never seen before, or None to let the robot guess."""
        ...


class BaseFeedbackSource:
    """Convenience base: context manager, no-op open/close, never answers when asked."""

    name = "base"

    def open(self) -> None:
        return None

    def close(self) -> None:
        return None

    def poll(self, view: StepView) -> list[FeedbackEvent]:
        return []

    def ask(self, view: StepView, options: list[Atom]) -> Atom | None:
        return None

    def __enter__(self) -> BaseFeedbackSource:
        self.open()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()
