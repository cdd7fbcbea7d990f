"""The console teacher: a person at the web teaching console (``teachrl console``).

The page's clicks, keys, typed phrases and recognized speech arrive on the web server's threads;
:meth:`ConsoleTeacher.say` validates each against the vocabulary and queues it, and the teaching
loop drains the queue at its next step through :meth:`ConsoleTeacher.poll`, as it drains a
keyboard. When the robot asks what to do in an unseen r-state, :meth:`ConsoleTeacher.ask` blocks
the loop's worker until the page answers (a click on one of the offered r-actions, or a command
said or typed that is among them), "stop" is given, or the timeout passes: the robot stands
still meanwhile, and the loop counts that wall time as robot time.

Every event is dated back to the moment it was given (robot time at the poll, less the wall
seconds since), as the terminal's keyboard does: the console paces the robot clock to the wall
clock, so a qualifier is credited to what the person saw.
"""

from __future__ import annotations

import itertools
import queue
import threading
import time as wallclock
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from teachrl.core.relational import Atom
from teachrl.core.vocabulary import Meaning, MeaningKind, Vocabulary
from teachrl.tasks.base import Task
from teachrl.teachers.protocol import BaseFeedbackSource, FeedbackEvent, StepView

INPUTS = ("button", "key", "typed", "speech", "answer", "api")
"""How a person may give feedback at the console (kept in each event's ``extra["input"]``)."""
LONGEST_PHRASE = 200
"""Characters: anything longer is no vocabulary phrase, refused before it is looked up."""


class UnknownPhrase(ValueError):
    """A phrase that is not in the vocabulary (the API answers 400 naming it)."""


@dataclass(frozen=True)
class Given:
    """One piece of feedback as the page gave it, before the loop takes it."""

    id: int
    """The console's number for it: the page matches the loop's outcome to what it showed."""
    text: str
    meaning: Meaning
    how: str
    wall: float
    confidence: float = 1.0
    intensity: float = 1.0
    extra: dict[str, Any] = field(default_factory=dict)
    answer: Atom | None = None
    """For a click on a question's r-action: the action atom chosen."""


@dataclass
class Question:
    """The robot's question in an unseen r-state: which of these r-actions?"""

    id: int
    options: list[Atom]
    rstate: str
    asked_wall: float


class ConsoleTeacher(BaseFeedbackSource):
    """Feedback from the web console, queued by the server's threads and polled by the loop.

    Args:
        vocabulary: the phrases a person may use.
        ask_timeout: wall seconds the robot waits for an answer when it asks (None: forever).
        on_ask: called (from the loop's worker) with the question when the robot asks, and with
            None when the question is over, so the page can show and hide it.
        while_asking: called (from the loop's worker) every few hundredths of a second while the
            robot waits for an answer, so its owner can go on serving requests meanwhile.
    """

    name = "console"
    holds_while_asking = True

    def __init__(
        self,
        vocabulary: Vocabulary,
        ask_timeout: float | None = 60.0,
        on_ask: Callable[[Question | None], None] | None = None,
        while_asking: Callable[[], None] | None = None,
    ) -> None:
        self.vocabulary = vocabulary
        self.ask_timeout = ask_timeout
        self.on_ask = on_ask
        self.while_asking = while_asking
        self.on_given: Callable[[], None] | None = None
        """Called (from the giving thread) when feedback is queued, so the loop can wake."""
        self._queue: queue.Queue[Given] = queue.Queue()
        self._held: list[Given] = []
        self._ids = itertools.count(1)
        self._lock = threading.Lock()
        self._closed = threading.Event()
        self._withdrawn = threading.Event()
        self._cut: float | None = None
        """When the person left the episode (``withdraw``): what came after is held back."""
        self.question: Question | None = None
        """The question the robot is waiting on, or None."""
        self.last_answer: Given | None = None
        """What answered the latest question (a click on an r-action, or a command given)."""

    # -- from the page (any thread) -------------------------------------------------------
    def meaning_of(self, text: str, how: str = "typed") -> Meaning:
        """The vocabulary meaning of ``text`` (a key for ``how == "key"``).

        Raises:
            UnknownPhrase: ``text`` is empty, too long or not in the vocabulary.
        """
        if how not in INPUTS:
            raise UnknownPhrase(f"unknown input {how!r}; one of {', '.join(INPUTS)}")
        if not isinstance(text, str) or not text.strip() or len(text) > LONGEST_PHRASE:
            raise UnknownPhrase(f"a phrase is 1 to {LONGEST_PHRASE} characters")
        meaning = self.vocabulary.by_key(text) if how == "key" else None
        if meaning is None:
            meaning = self.vocabulary.lookup(text)
        if meaning is None:
            raise UnknownPhrase(f"{text.strip()!r} is not in the vocabulary")
        return meaning

    def say(
        self,
        text: str,
        how: str = "typed",
        confidence: float = 1.0,
        intensity: float = 1.0,
        extra: dict[str, Any] | None = None,
    ) -> Given:
        """Queue a phrase (a click, a key, typed text, recognized speech) for the loop.

        Raises:
            UnknownPhrase: it is not in the vocabulary; nothing is queued.
        """
        meaning = self.meaning_of(text, how)
        given = Given(
            next(self._ids),
            text.strip(),
            meaning,
            how,
            wallclock.monotonic(),
            float(confidence),
            float(intensity),
            dict(extra or {}),
        )
        self._put(given)
        return given

    @property
    def pending(self) -> bool:
        """Whether feedback is waiting for the loop's next poll."""
        return not self._queue.empty()

    def _put(self, given: Given) -> None:
        self._queue.put(given)
        if self.on_given is not None:
            self.on_given()

    def answer(self, question_id: int, atom: Atom) -> Given:
        """Answer the robot's question ``question_id`` with the r-action ``atom``.

        Raises:
            UnknownPhrase: no such question is open, or ``atom`` is not one of its options.
        """
        question = self.question
        if question is None or question.id != question_id:
            raise UnknownPhrase("the robot is not asking that question (any more)")
        if atom not in question.options:
            raise UnknownPhrase(f"{atom} is not one of the r-actions offered")
        phrases = self.vocabulary.commands_for(atom)
        meaning = phrases[0] if phrases else Meaning(str(atom), MeaningKind.COMMAND, command=atom)
        given = Given(
            next(self._ids), str(atom), meaning, "answer", wallclock.monotonic(), answer=atom
        )
        self._put(given)
        return given

    # -- the protocol (the loop's worker) --------------------------------------------------
    def open(self) -> None:
        self._closed.clear()

    def close(self) -> None:
        """Release a waiting question (the robot guesses) and stop waiting."""
        self._closed.set()

    def withdraw(self, withdrawn: bool = True) -> None:
        """The person leaves the robot's episode now (any thread; False: they are back).

        A question the robot is waiting on is released unanswered, and every later one is
        answered at once with no answer. What is given from this moment on is held back from
        :meth:`poll` until :meth:`hand_over`: the console does this when the person records a
        demonstration, so that their first command after the click drives the demonstration,
        while what they said before it still goes to the episode they left.
        """
        if withdrawn:
            self._cut = wallclock.monotonic()
            self._withdrawn.set()
        else:
            self._withdrawn.clear()
            self._cut = None

    def hand_over(self) -> int:
        """After :meth:`withdraw`: drop what was given before it that no poll has taken (and
        any answer), and let later polls take what came after; return how many were dropped."""
        cut = self._cut if self._cut is not None else wallclock.monotonic()
        waiting = self._drain()
        self._held = [g for g in waiting if g.wall >= cut and g.answer is None]
        self._cut = None
        return len(waiting) - len(self._held)

    def _drain(self) -> list[Given]:
        """Everything held or queued, in the order it was given; none is left behind."""
        waiting, self._held = self._held, []
        while True:
            try:
                waiting.append(self._queue.get_nowait())
            except queue.Empty:
                return waiting

    def _after_cut(self, given: Given) -> bool:
        cut = self._cut
        return cut is not None and given.wall >= cut

    def poll(self, view: StepView) -> list[FeedbackEvent]:
        """Everything given since the last poll, dated back to when it was given (after
        :meth:`withdraw`, only what was given before it)."""
        now = wallclock.monotonic()
        events = []
        for given in self._drain():
            if self._after_cut(given):
                self._held.append(given)  # for the demonstration: see hand_over()
            elif given.answer is None:  # an answer that came after its question was over: none
                events.append(self._event(given, view, now))
        return events

    def ask(self, view: StepView, options: list[Atom]) -> Atom | None:
        """Wait for the page to choose among ``options``; None on timeout, "stop" or close.

        Other feedback given meanwhile is kept for the next poll."""
        self.last_answer = None
        with self._lock:
            self.question = Question(
                next(self._ids), list(options), str(view.rstate), wallclock.monotonic()
            )
        if self.on_ask is not None:
            self.on_ask(self.question)
        deadline = None if self.ask_timeout is None else wallclock.monotonic() + self.ask_timeout
        try:
            while not (self._closed.is_set() or self._withdrawn.is_set()):
                left = None if deadline is None else deadline - wallclock.monotonic()
                if left is not None and left <= 0:
                    return None
                if self.while_asking is not None:
                    self.while_asking()
                try:
                    given = self._queue.get(timeout=0.05 if left is None else min(left, 0.05))
                except queue.Empty:
                    continue
                if self._after_cut(given):  # the person has left: not an answer to this
                    self._held.append(given)
                    return None
                if given.answer is not None:
                    if given.answer in options:
                        self.last_answer = given
                        return given.answer
                    continue
                meaning = given.meaning
                if meaning.kind is MeaningKind.COMMAND and meaning.command in options:
                    self.last_answer = given
                    return meaning.command
                self._held.append(given)
                if meaning.kind is MeaningKind.CONTROL and meaning.control == "stop":
                    return None
            return None
        finally:
            with self._lock:
                self.question = None
            if self.on_ask is not None:
                self.on_ask(None)

    def _event(self, given: Given, view: StepView, now: float) -> FeedbackEvent:
        t = max(0.0, view.time - (now - given.wall))
        extra = {**given.extra, "input": given.how, "console_id": given.id}
        return FeedbackEvent(
            t, given.text, given.meaning, self.name, given.confidence, given.intensity, extra
        )


def make_console_teacher(
    task: Task, rng: np.random.Generator, options: dict[str, Any]
) -> ConsoleTeacher:
    """The registry's factory: options ``vocabulary`` (a path) and ``ask_timeout`` (seconds)."""
    from teachrl.errors import UserError
    from teachrl.storage.vocabulary import load_vocabulary

    options = dict(options)
    vocabulary = load_vocabulary(options.pop("vocabulary", None), task)
    timeout = options.pop("ask_timeout", 60.0)
    if options:
        raise UserError(
            f"unknown option(s) {', '.join(sorted(options))} for the console teacher; "
            "choose from vocabulary, ask_timeout"
        )
    return ConsoleTeacher(vocabulary, float(timeout) if timeout is not None else None)
