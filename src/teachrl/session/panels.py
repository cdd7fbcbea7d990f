"""The terminal's panels: what ``teachrl teach`` and ``teachrl demos record`` show.

Rich renderables only; the teaching loop (:mod:`teachrl.session.terminal`) and the recording of
demonstrations (:mod:`teachrl.session.recording`) update them and never draw themselves.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Sequence
from typing import Any

from rich.console import Group
from rich.panel import Panel
from rich.table import Table
from rich.text import Text

from teachrl.core.relational import RState
from teachrl.core.vocabulary import MeaningKind, Vocabulary
from teachrl.session.loop import EpisodeReport, StepReport, TeachingSession
from teachrl.tasks import Task
from teachrl.teachers.protocol import FeedbackEvent

ASK_TEXT = "I don't know what to do here: which action?"


def key_help(vocabulary: Vocabulary) -> str:
    """One line naming every bound key: ``w forward · s backward · ...``."""
    return "  ".join(f"{m.key} {m.phrase}" for m in vocabulary if m.key is not None)


def said(event: FeedbackEvent) -> str:
    """What the person gave, as they gave it: a key with its phrase (``d (right)``)."""
    if (
        event.meaning is not None
        and event.extra.get("input") == "key"
        and event.meaning.phrase != event.text
    ):
        return f"{event.text} ({event.meaning.phrase})"
    return event.text


def describe_event(event: FeedbackEvent) -> Text:
    """How the live view shows a feedback event (in its "heard" row)."""
    if event.meaning is None:
        return Text(f"'{event.text}' is not in the vocabulary", style="red")
    if event.extra.get("refused"):
        return _refused(event)
    style = {"qualifier": "cyan", "command": "green", "control": "magenta"}[event.meaning.kind]
    return Text(f"'{said(event)}' -> {event.meaning.describe()}", style=style)


def _refused(event: FeedbackEvent) -> Text:
    command = event.meaning.command if event.meaning is not None else None
    return Text(f"'{said(event)}' refused: {command} cannot apply in this r-state", style="yellow")


class TeachView:
    """The live view of a teaching session (a rich renderable, refreshed in the background)."""

    def __init__(
        self, task: Task, vocabulary: Vocabulary, episodes: int, typing: Callable[[], str | None]
    ) -> None:
        self.task = task
        self.vocabulary = vocabulary
        self.episodes = episodes
        self.typing = typing
        self.episode = 0
        self.report: StepReport | None = None
        self.frame_text = ""
        self.total = 0.0
        self.asking = False
        self.asked_in: RState | None = None
        """The r-state the robot asks about (shown with the question)."""
        self.heard: deque[Text] = deque(maxlen=6)
        self.results: list[EpisodeReport] = []
        self.status = ""

    def begin(self, episode: int, session: TeachingSession) -> None:
        """A new episode starts."""
        self.episode, self.report, self.total = episode, None, 0.0
        self.frame_text = self.task.describe(session.frame)
        self.status = ""

    def on_step(self, report: StepReport, session: TeachingSession) -> None:
        """A step happened."""
        self.report = report
        self.total += report.reward_task + report.reward_user
        self.frame_text = self.task.describe(session.frame)
        for event in report.refused:
            if not event.extra.get("refused"):  # one marked refused was shown so when heard
                self.heard.appendleft(_refused(event))

    def on_heard(self, event: FeedbackEvent) -> None:
        """The teacher heard something."""
        self.heard.appendleft(describe_event(event))

    def on_recognition(self, heard: Any) -> None:
        """The microphone heard something (a :class:`teachrl.speech.recognizer.Recognition`)."""
        if heard.text is None:
            guess = f" (best guess '{heard.best}')" if heard.best else ""
            self.heard.appendleft(Text(f"did not catch that{guess}", style="yellow"))
            return
        meaning = heard.meaning.describe() if heard.meaning is not None else "not in the vocabulary"
        self.heard.appendleft(
            Text(f"'{heard.text}' -> {meaning}  ({heard.confidence:.0%} sure)", style="cyan")
        )

    def __rich__(self) -> Panel:
        r = self.report
        done = self.results
        wins = sum(e.success for e in done)
        grid = Table.grid(padding=(0, 1))
        grid.add_column(style="bold", justify="right")
        grid.add_column()
        header = f"episode {self.episode + 1}/{self.episodes}"
        if done:
            header += f"   successes {wins}/{len(done)}"
        grid.add_row("", header)
        if r is not None:
            grid.add_row("step", f"{r.step}   robot time {r.time:.2f} s")
        grid.add_row("state", self.frame_text)
        if r is not None:
            grid.add_row("r-state", str(r.next_rstate))
            action = str(r.raction) if r.raction is not None else "-"
            # What brought the robot to the r-state above, decided in the one before it.
            grid.add_row("last r-action", f"{action}  ({r.how})")
            grid.add_row(
                "reward",
                f"task {r.reward_task:+.0f}  user {r.reward_user:+.1f}  total {self.total:+.1f}",
            )
        heard = list(self.heard) or [Text("(nothing yet)", style="dim")]
        grid.add_row("heard", Group(*heard))
        typing = self.typing()
        if typing is not None:
            grid.add_row("typing", Text(typing + "_", style="bold"))
        parts: list[Any] = [grid]
        if self.asking:
            parts.append(
                Text(ASK_TEXT + "  (a command key, or / and a phrase)", style="bold yellow")
            )
            if self.asked_in is not None:
                parts.append(Text(f"  (here: {self.asked_in})", style="yellow"))
        if self.status:
            parts.append(Text(self.status, style="bold"))
        parts.append(Text("keys: " + key_help(self.vocabulary), style="dim"))
        parts.append(Text("type a phrase: / then the words, Enter.  Ctrl-C quits.", style="dim"))
        return Panel(Group(*parts), title="teachrl teach", border_style="blue")


class RecordView:
    """The live view while a person demonstrates."""

    def __init__(
        self, task: Task, vocabulary: Vocabulary, count: int, typing: Callable[[], str | None]
    ) -> None:
        self.task = task
        self.vocabulary = vocabulary
        self.count = count
        self.typing = typing
        self.index = 0
        self.steps = 0
        self.frame_text = ""
        self.rstate = ""
        self.last = ""
        self.heard: deque[Text] = deque(maxlen=4)
        self.status = ""

    def on_heard(self, event: FeedbackEvent) -> None:
        """The keyboard heard something."""
        self.heard.appendleft(describe_event(event))

    def __rich__(self) -> Panel:
        grid = Table.grid(padding=(0, 1))
        grid.add_column(style="bold", justify="right")
        grid.add_column()
        grid.add_row("", f"demonstration {self.index + 1}/{self.count}   step {self.steps}")
        grid.add_row("state", self.frame_text)
        grid.add_row("r-state", self.rstate)
        grid.add_row("last", self.last or "-")
        grid.add_row("heard", Group(*(list(self.heard) or [Text("(nothing yet)", style="dim")])))
        typing = self.typing()
        if typing is not None:
            grid.add_row("typing", Text(typing + "_", style="bold"))
        commands = "  ".join(
            f"{m.key} {m.phrase}"
            for m in self.vocabulary
            if m.key is not None and m.kind is not MeaningKind.QUALIFIER
        )
        parts: list[Any] = [grid]
        if self.status:
            parts.append(Text(self.status, style="bold"))
        parts.append(Text("keys: " + commands, style="dim"))
        parts.append(
            Text("one key, one step; stop ends it, undo restarts it; Ctrl-C quits", style="dim")
        )
        return Panel(Group(*parts), title="teachrl demos record", border_style="green")


def summary(episodes: Sequence[EpisodeReport]) -> Table:
    """One row per episode taught: outcome, steps, reward, interventions."""
    table = Table(title="teaching session")
    for column in ("episode", "outcome", "steps", "reward", "feedback", "asked"):
        table.add_column(column)
    for r in episodes:
        fb = sum(v for k, v in r.interventions.items() if k != "asked")
        table.add_row(
            str(r.episode + 1),
            r.outcome + (" (stopped)" if r.stopped else ""),
            str(r.steps),
            f"{r.reward:+.1f}",
            str(fb),
            str(r.interventions.get("asked", 0)),
        )
    return table
