"""The keyboard teacher: single keys and typed words from the terminal, without blocking the loop.

In a terminal (a tty), keys are read one at a time by a background thread with the terminal in
cbreak mode:

- a key bound in the vocabulary (``key = "w"``) acts at once ("w" is "forward");
- ``/``, ``:`` or the space bar starts typing a word or phrase, and Enter sends it (any other
  unbound character starts typing too, so ``bad`` + Enter works); Backspace edits and Esc
  cancels;
- a word not in the vocabulary becomes an event with ``meaning=None``, which the display shows
  as "not in the vocabulary"; nothing typed ever crashes the loop.

When standard input is not a terminal (a pipe), it is read a line at a time: a line of one bound
key acts as the key, any other line is a phrase.

Events are stamped with the robot time at the moment the key was pressed: the session's clock is
read at each poll, and the wall time since the key press, scaled by ``time_scale`` (robot seconds
per wall second), is taken off, so a qualifier is credited to what the person saw.
"""

from __future__ import annotations

import contextlib
import os
import queue
import select
import sys
import threading
import time as wallclock
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any, TextIO

import numpy as np

from teachrl.core.relational import Atom
from teachrl.core.vocabulary import MeaningKind, Vocabulary
from teachrl.tasks.base import Task
from teachrl.teachers.protocol import BaseFeedbackSource, FeedbackEvent, StepView

START_TYPING = ("/", ":", " ")
"""Keys that start typing a word rather than acting as a binding."""
ENTER = ("\r", "\n")
BACKSPACE = ("\x7f", "\b")
ESCAPE = "\x1b"
CANCEL_LINE = "\x15"  # Ctrl-U


@dataclass(frozen=True)
class Keystroke:
    """Something the person entered: a bound key or a typed phrase, with its wall time."""

    text: str
    how: str
    """``key`` or ``typed``."""
    wall: float


class KeyDecoder:
    """Turns characters into :class:`Keystroke` objects (the pure part of the keyboard teacher).

    >>> from teachrl.storage.vocabulary import load_vocabulary
    >>> decoder = KeyDecoder(load_vocabulary())
    >>> [k.text for k in decoder.feed("w/bad\\r")]
    ['w', 'bad']
    """

    def __init__(self, vocabulary: Vocabulary) -> None:
        self.vocabulary = vocabulary
        self.buffer: str | None = None
        """The phrase being typed, or None when keys act as bindings."""

    def feed(self, chars: str, wall: float | None = None) -> list[Keystroke]:
        """Decode ``chars``; return what was entered."""
        wall = wallclock.monotonic() if wall is None else wall
        out: list[Keystroke] = []
        for ch in chars:
            if self.buffer is None:
                if ch in ENTER or ch in BACKSPACE or ch in (ESCAPE, CANCEL_LINE):
                    continue
                if ch not in START_TYPING and self.vocabulary.by_key(ch) is not None:
                    out.append(Keystroke(ch, "key", wall))
                elif ch in START_TYPING:
                    self.buffer = ""
                elif ch.isprintable():
                    self.buffer = ch
                continue
            if ch in ENTER:
                text, self.buffer = self.buffer.strip(), None
                if text:
                    out.append(Keystroke(text, "typed", wall))
            elif ch in BACKSPACE:
                self.buffer = self.buffer[:-1]
            elif ch in (ESCAPE, CANCEL_LINE):
                self.buffer = None
            elif ch.isprintable():
                self.buffer += ch
        return out

    def line(self, text: str, wall: float | None = None) -> list[Keystroke]:
        """Decode one line read from a pipe."""
        wall = wallclock.monotonic() if wall is None else wall
        text = text.strip()
        if not text:
            return []
        if len(text) == 1 and self.vocabulary.by_key(text) is not None:
            return [Keystroke(text, "key", wall)]
        return [Keystroke(text, "typed", wall)]


class KeyboardTeacher(BaseFeedbackSource):
    """A person at the terminal: keys and typed words become feedback events.

    Args:
        vocabulary: the words and key bindings.
        stream: where keys come from (default standard input).
        time_scale: robot seconds per wall second (the terminal's pacing), used to date each
            event back to the moment its key was pressed; None dates it at the poll.
        on_heard: called with every event as it is polled (the display shows it).
        ask_timeout: wall seconds to wait for an answer when the robot asks; None waits forever.
    """

    name = "keyboard"
    holds_while_asking = True

    def __init__(
        self,
        vocabulary: Vocabulary,
        stream: TextIO | None = None,
        time_scale: float | None = None,
        on_heard: Callable[[FeedbackEvent], None] | None = None,
        ask_timeout: float | None = 60.0,
    ) -> None:
        self.vocabulary = vocabulary
        self.stream = stream
        self.time_scale = time_scale
        self.on_heard = on_heard
        self.ask_timeout = ask_timeout
        self.decoder = KeyDecoder(vocabulary)
        self._keys: queue.Queue[Keystroke] = queue.Queue()
        self._held: list[FeedbackEvent] = []
        self._not_answers: list[FeedbackEvent] = []
        self.last_answer: FeedbackEvent | None = None
        """The key or phrase that answered the last question (None: none did)."""
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._saved_tty: Any = None
        self._fd: int | None = None
        self.asking = False
        """True while the robot waits for an answer (the display shows the question)."""

    # -- device ---------------------------------------------------------------------------
    @property
    def typing(self) -> str | None:
        """The phrase being typed, for the display (None when not typing)."""
        return self.decoder.buffer

    def open(self) -> None:
        """Start reading keys in the background (cbreak mode on a terminal)."""
        if self._thread is not None:
            return
        stream = self.stream if self.stream is not None else sys.stdin
        try:
            self._fd = stream.fileno()
        except (AttributeError, OSError, ValueError):
            self._fd = None
        is_tty = self._fd is not None and os.isatty(self._fd)
        if is_tty:
            import termios
            import tty

            assert self._fd is not None
            self._saved_tty = termios.tcgetattr(self._fd)
            tty.setcbreak(self._fd)
        self._stop.clear()
        target = self._read_keys if is_tty else self._read_lines
        self._thread = threading.Thread(target=target, args=(stream,), daemon=True)
        self._thread.start()

    def close(self) -> None:
        """Stop reading and give the terminal back as it was."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=0.5)
            self._thread = None
        if self._saved_tty is not None and self._fd is not None:
            import termios

            with contextlib.suppress(OSError):
                termios.tcsetattr(self._fd, termios.TCSADRAIN, self._saved_tty)
            self._saved_tty = None

    def _read_keys(self, stream: TextIO) -> None:
        assert self._fd is not None
        while not self._stop.is_set():
            ready, _, _ = select.select([self._fd], [], [], 0.05)
            if not ready:
                continue
            try:
                data = os.read(self._fd, 64)
            except OSError:
                return
            if not data:
                return
            for k in self.decoder.feed(data.decode("utf-8", errors="replace")):
                self._keys.put(k)

    def _read_lines(self, stream: TextIO) -> None:
        if self._fd is None:  # no descriptor to wait on: a plain blocking reader
            for line in stream:
                if self._stop.is_set():
                    return
                for k in self.decoder.line(line):
                    self._keys.put(k)
            return
        # Raw reads, not readline(): a buffered reader would hide waiting lines from select().
        pending: bytes = b""
        while not self._stop.is_set():
            ready, _, _ = select.select([self._fd], [], [], 0.05)
            if not ready:
                continue
            try:
                data = os.read(self._fd, 4096)
            except OSError:
                return
            if not data:
                return
            pending += data
            *lines, rest = pending.split(b"\n")
            pending = rest
            for raw in lines:
                for k in self.decoder.line(raw.decode("utf-8", errors="replace")):
                    self._keys.put(k)

    def type(self, chars: str) -> None:
        """Enter ``chars`` as if typed (tests, and a display forwarding its own keys)."""
        for k in self.decoder.feed(chars):
            self._keys.put(k)

    # -- the protocol ---------------------------------------------------------------------
    def poll(self, view: StepView) -> list[FeedbackEvent]:
        """Everything entered since the last poll, dated back to when it was entered."""
        now = wallclock.monotonic()
        events, self._held = self._held, []  # held while asking: shown already
        while True:
            try:
                k = self._keys.get_nowait()
            except queue.Empty:
                break
            event = self._event(k, view, now)
            if self.on_heard is not None:
                self.on_heard(event)
            events.append(event)
        return events

    def ask(self, view: StepView, options: list[Atom]) -> Atom | None:
        """Wait for a command (a key or a typed phrase) saying what to do; None on timeout or
        "stop". Other feedback typed meanwhile is kept for the next poll."""
        self.asking = True
        self.last_answer = None
        deadline = None if self.ask_timeout is None else wallclock.monotonic() + self.ask_timeout
        try:
            while True:
                left = None if deadline is None else deadline - wallclock.monotonic()
                if left is not None and left <= 0:
                    return None
                try:
                    k = self._keys.get(timeout=0.1 if left is None else min(left, 0.1))
                except queue.Empty:
                    continue
                event = self._event(k, view, wallclock.monotonic())
                meaning = event.meaning
                if (
                    meaning is not None
                    and meaning.kind is MeaningKind.COMMAND
                    and meaning.command not in options
                ):  # shown as refused at once: the robot, still waiting, will not take it
                    event = replace(event, extra={**event.extra, "refused": True})
                if self.on_heard is not None:
                    self.on_heard(event)
                if meaning is None:
                    self._held.append(event)  # recorded as "not in the vocabulary"
                    continue
                if meaning.kind is MeaningKind.COMMAND and meaning.command in options:
                    self.last_answer = event
                    return meaning.command
                if meaning.kind is MeaningKind.CONTROL and meaning.control == "stop":
                    self._held.append(event)
                    return None
                if meaning.kind is not MeaningKind.COMMAND:
                    self._held.append(event)
                else:  # a command the robot cannot take here is no answer: refused
                    self._not_answers.append(event)
        finally:
            self.asking = False

    def take_not_answers(self) -> list[FeedbackEvent]:
        """The commands typed during the last question that were none of its options (the
        loop records them as refused)."""
        taken, self._not_answers = self._not_answers, []
        return taken

    def _event(self, k: Keystroke, view: StepView, now: float) -> FeedbackEvent:
        meaning = self.vocabulary.by_key(k.text) if k.how == "key" else None
        if meaning is None:
            meaning = self.vocabulary.lookup(k.text)
        t = view.time
        if self.time_scale is not None:
            t = max(0.0, view.time - (now - k.wall) * self.time_scale)
        return FeedbackEvent(t, k.text, meaning, self.name, 1.0, 1.0, {"input": k.how})


def make_keyboard_teacher(
    task: Task, rng: np.random.Generator, options: dict[str, Any]
) -> KeyboardTeacher:
    """The registry's factory: options ``vocabulary`` (a path) and ``time_scale``."""
    from teachrl.errors import UserError
    from teachrl.storage.vocabulary import load_vocabulary

    options = dict(options)
    vocabulary = load_vocabulary(options.pop("vocabulary", None), task)
    scale = options.pop("time_scale", None)
    if options:
        raise UserError(
            f"unknown option(s) {', '.join(sorted(options))} for the keyboard teacher; "
            "choose from vocabulary, time_scale"
        )
    return KeyboardTeacher(vocabulary, time_scale=float(scale) if scale is not None else None)
