"""Teaching from a terminal: watch the robot try, type or say feedback, answer when it asks.

:func:`teach` is the plain function behind ``teachrl teach``: the robot runs episodes with its
current policy (a saved policy, or one seeded from demonstrations), paced so that a person can
follow it, while a live view shows the state, the r-state, the r-action chosen and why, the
rewards and the feedback heard. Keys and typed words (or, with ``voice``, speech) are feedback
events for the teaching loop; in an r-state it never met, the robot stops and asks which action
to take. The table learned is saved at the end, even when the person quits with Ctrl-C.

The panels it shows are :mod:`teachrl.session.panels`; recording demonstrations by keys
(``teachrl demos record``) is :mod:`teachrl.session.recording`.
"""

from __future__ import annotations

import contextlib
import time as wallclock
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console
from rich.live import Live
from rich.text import Text

from teachrl.core.qtable import QTable
from teachrl.core.relational import Atom
from teachrl.core.rq import RQConfig
from teachrl.core.vocabulary import MeaningKind, Vocabulary
from teachrl.errors import UserError
from teachrl.session.loop import (
    EpisodeReport,
    LoopConfig,
    StepReport,
    TeachingSession,
    WallPacer,
)
from teachrl.session.panels import TeachView
from teachrl.session.training import starting_learner
from teachrl.stopping import stops_held
from teachrl.storage.vocabulary import load_vocabulary
from teachrl.tasks import Task, get_task, make_limited_env
from teachrl.teachers.keyboard import KeyboardTeacher
from teachrl.teachers.protocol import (
    TEACHING_SPEED,
    BaseFeedbackSource,
    FeedbackEvent,
    FeedbackSource,
    StepView,
)


@dataclass(frozen=True)
class TeachConfig:
    """What ``teachrl teach`` does."""

    env: str | None = None
    """Robot environment (None: the task's default)."""
    task: str = "pickplace"
    """Task name."""
    task_options: dict[str, Any] = field(default_factory=dict)
    """Options of the task (navigation: ``{"rooms": "plain"}``)."""
    episodes: int = 5
    """Episodes to teach."""
    policy: Path | None = None
    """Start from this saved policy (else from ``demos`` scripted demonstrations)."""
    demos: int = 5
    """Scripted demonstrations to start from when there is no policy (0: start knowing nothing,
    so the robot asks in every new r-state)."""
    out: Path | None = None
    """Where to save the table learned (JSON policy)."""
    vocabulary: Path | None = None
    """A vocabulary file (default: the task's own)."""
    voice: bool = False
    """Listen to the microphone too (the ``speech`` extra)."""
    speaker: Path | None = None
    """With ``voice``: a speaker profile file to start adapted from and keep up to date."""
    phrase_confidence: float | None = None
    """With ``voice``: the recognizer's ``keyword_phrase_confidence`` (None: its default, off)."""
    store: Path | None = None
    """Session records database (default: the user's data directory)."""
    record: bool = True
    """Write session records."""
    speed: float = TEACHING_SPEED
    """The robot clock's speed (``LoopConfig.speed``): the fraction of the simulator's own speed
    at which the robot moves, so below 1 it is slowed down for a person to follow. Robot time is
    motion / speed: the same episode takes four times the robot time at 0.25 as at 1, as a
    robot moving four times slower would."""
    steps: int | None = None
    """Longest episode in steps (the environment's default when None)."""
    seed: int = 0
    """Seed of the tasks and of the robot's choices."""
    ask_timeout: float | None = 60.0
    """Wall seconds to wait for an answer when the robot asks (None: forever)."""
    rq: RQConfig = field(default_factory=RQConfig)
    """rQ-learning hyper-parameters."""
    resumed: dict[str, Any] = field(default_factory=dict)
    """The meta of the policy ``--resume`` goes on teaching (its episodes and origin carry on)."""

    def __post_init__(self) -> None:
        if self.episodes < 1:
            raise UserError("--episodes must be at least 1")
        if not 0 < self.speed <= 100:
            raise UserError("--speed must be in (0, 100] (the fraction of full speed)")
        if self.demos < 0:
            raise UserError("--demos must be >= 0")
        if self.steps is not None and self.steps < 1:
            raise UserError("--steps must be at least 1")
        if self.ask_timeout is not None and self.ask_timeout <= 0:
            raise UserError("--ask-timeout must be > 0")


@dataclass
class TeachResult:
    """What a teaching session produced."""

    table: QTable
    task: Task
    episodes: list[EpisodeReport]
    saved: Path | None
    session_id: int | None
    interrupted: bool


class _Watched(BaseFeedbackSource):
    """A teacher wrapper that tells the view when the robot is asking (any teacher may answer).

    With more than one source (the microphone and the keys), a question is answered by
    whichever first gives a command the robot may take: both are polled until then (or until
    ``ask_timeout``, or a "stop"). Qualifiers and controls given meanwhile are held for the
    loop's next poll; a command the robot may not take is no answer, and is recorded as
    refused, as the keys alone do.
    """

    name = "terminal"

    def __init__(
        self,
        inner: FeedbackSource,
        view: TeachView,
        refresh: Callable[[], None],
        ask_timeout: float | None = None,
    ) -> None:
        self.inner = inner
        self.view = view
        self.refresh = refresh
        self.ask_timeout = ask_timeout
        self.extra: list[FeedbackSource] = []
        """More sources polled along with ``inner`` (the keyboard, beside the microphone)."""
        self._held: list[FeedbackEvent] = []
        self._not_answers: list[FeedbackEvent] = []
        self._answer: FeedbackEvent | None = None
        self._failed: set[int] = set()
        """Sources whose failure the view has been told of."""

    @property
    def holds_while_asking(self) -> bool:  # type: ignore[override]
        """Whether feedback given during a question is held for the next poll (see the
        protocol): always with several sources, else as the source beneath does."""
        return bool(self.extra) or bool(getattr(self.inner, "holds_while_asking", False))

    def take_not_answers(self) -> list[FeedbackEvent]:
        """The commands given during the last question that were none of its options, from
        every source (the loop records them as refused)."""
        taken, self._not_answers = self._not_answers, []
        for source in (self.inner, *self.extra):
            take = getattr(source, "take_not_answers", None)
            if take is not None:
                taken += take()
        return taken

    @property
    def last_answer(self) -> FeedbackEvent | None:
        """The event that answered the last question (None: none did, or it is not known)."""
        return self._answer

    @property
    def last_latency(self) -> float | None:
        """The decision time the source beneath stated for its last answer (a simulated
        teacher's), which the loop counts as the robot's wait; None where the loop measures the
        wait itself (a person, or several sources polled in real time)."""
        if self.extra:
            return None
        latency = getattr(self.inner, "last_latency", None)
        return float(latency) if latency is not None else None

    def open(self) -> None:
        self.inner.open()
        for s in self.extra:
            s.open()

    def close(self) -> None:
        for s in self.extra:
            s.close()
        self.inner.close()

    def poll(self, view: StepView) -> list[FeedbackEvent]:
        held, self._held = self._held, []
        return held + self._poll_sources(view)

    def _poll_sources(self, view: StepView) -> list[FeedbackEvent]:
        events = [e for source in (self.inner, *self.extra) for e in source.poll(view)]
        for source in (self.inner, *self.extra):
            # A source that failed in its own thread (the microphone unplugged) hears nothing
            # more: said once, in the heard panel, while the other sources teach on.
            error = getattr(source, "error", None)
            if error is not None and id(source) not in self._failed:
                self._failed.add(id(source))
                others = " (the keys still work)" if self.extra else ""
                self.view.heard.appendleft(Text(f"{error}{others}", style="bold red"))
        return events

    def ask(self, view: StepView, options: list[Atom]) -> Atom | None:
        self.view.asking, self.view.asked_in = True, view.rstate
        self.refresh()
        self._answer = None
        try:
            if not self.extra:
                answer = self.inner.ask(view, options)
                given = getattr(self.inner, "last_answer", None)
                self._answer = given if isinstance(given, FeedbackEvent) else None
                return answer
            return self._ask_every_source(view, options)
        finally:
            self.view.asking = False

    def _ask_every_source(self, view: StepView, options: list[Atom]) -> Atom | None:
        deadline = None if self.ask_timeout is None else wallclock.monotonic() + self.ask_timeout
        while deadline is None or wallclock.monotonic() < deadline:
            for event in self._poll_sources(view):
                meaning = event.meaning
                if meaning is not None and meaning.kind is MeaningKind.COMMAND:
                    if meaning.command in options:
                        self._answer = event
                        return meaning.command
                    self._not_answers.append(event)  # no answer, nor for later: refused
                    continue
                self._held.append(event)
                if meaning is not None and meaning.control == "stop":
                    return None
            wallclock.sleep(0.05)
        return None


def _speech_teacher(
    vocabulary: Vocabulary,
    on_heard: Callable[[Any], None],
    speaker: Path | None = None,
    phrase_confidence: float | None = None,
) -> Any:
    # The speech extra; its errors are UserErrors.
    from teachrl.speech.recognizer import recognizer_config
    from teachrl.teachers.speech import SpeechTeacher

    config = recognizer_config(speaker=speaker, phrase_confidence=phrase_confidence)
    return SpeechTeacher(vocabulary, on_heard=on_heard, config=config)


def teach(
    config: TeachConfig,
    console: Console | None = None,
    teacher: FeedbackSource | None = None,
    recorder: Any = None,
) -> TeachResult:
    """Run a terminal teaching session; see :class:`TeachConfig`.

    Args:
        config: what to do.
        console: where the live view goes (default: standard output).
        teacher: a ready teacher instead of the keyboard (and microphone with ``voice``).
        recorder: a ready session recorder instead of one built from ``config``.
    """
    console = console or Console()
    task = get_task(config.task, **config.task_options)
    env_name = config.env or task.default_env
    if env_name not in task.envs:
        raise UserError(
            f"task {task.name} has no environment {env_name!r}; choose from {', '.join(task.envs)}"
        )
    if config.out is not None and config.out.is_dir():
        raise UserError(f"--out {config.out} is a directory; give a file name")
    vocabulary = load_vocabulary(config.vocabulary, task)
    seeds = np.random.SeedSequence(config.seed).spawn(3)
    demo_rng, learn_rng, task_rng = (np.random.default_rng(s) for s in seeds)
    learner = starting_learner(task, config.rq, demo_rng, config.policy, config.demos)
    env = make_limited_env(task, env_name, config.steps)

    # The loop's clock is the robot's at `speed`, which the terminal paces to the wall clock.
    keyboard = KeyboardTeacher(vocabulary, time_scale=1.0, ask_timeout=config.ask_timeout)
    view = TeachView(task, vocabulary, config.episodes, lambda: keyboard.typing)
    keyboard.on_heard = view.on_heard
    live = Live(view, console=console, refresh_per_second=12, auto_refresh=True)
    if teacher is None:
        if config.voice:
            inner: FeedbackSource = _speech_teacher(
                vocabulary, view.on_recognition, config.speaker, config.phrase_confidence
            )
            watched = _Watched(inner, view, live.refresh, config.ask_timeout)
            watched.extra.append(keyboard)
        else:
            watched = _Watched(keyboard, view, live.refresh)
    else:
        watched = _Watched(teacher, view, live.refresh)

    own_recorder = False
    if recorder is None and config.record:
        from teachrl.storage.sessions import SessionRecorder

        recorder = SessionRecorder(
            config.store,
            {
                "command": "teach",
                "condition": "teach",
                "task": task.name,
                "env": env_name,
                "seed": config.seed,
                "episodes": config.episodes,
                "speed": config.speed,
                "policy": str(config.policy) if config.policy else None,
                "demos": config.demos if config.policy is None else 0,
                "voice": config.voice,
            },
        )
        own_recorder = True

    loop = LoopConfig(speed=config.speed)
    session: TeachingSession

    def on_step(report: StepReport) -> None:
        if recorder is not None:
            recorder.on_step(report)  # the loop puts the answer among its events
        view.on_step(report, session)

    session = TeachingSession(task, env, learner, learn_rng, watched, loop, on_step=on_step)
    reports: list[EpisodeReport] = []
    interrupted = completed = False
    failure: BaseException | None = None
    from teachrl.speech.microphone import NoMicrophone  # the speech extra's: only here

    try:
        try:
            watched.open()
        except NoMicrophone as exc:  # teach has its own ways on without one
            raise NoMicrophone(
                exc.why,
                "or teach without --voice, by keys, or in teachrl console, whose push-to-talk "
                "hears the browser's microphone",
            ) from None
        with live:
            for n in range(config.episodes):
                session.begin(seed=int(task_rng.integers(2**31)))
                view.begin(n, session)
                # The robot clock (motion at `speed`, and waits) paced to the wall clock.
                pacer = WallPacer()
                pacer.rebase(session)
                while not session.done:
                    session.step()
                    pacer(session)
                session.end_episode()
                report = session.report()
                reports.append(report)
                view.results.append(report)
                if recorder is not None:
                    recorder.on_episode(report)
                if config.out is not None:  # a checkpoint: a dying session keeps its episodes
                    with stops_held():  # a Ctrl-C during the save stops after it
                        _save_taught(config, env_name, learner.table, task, len(reports))
                view.status = (
                    f"episode {n + 1}: {report.outcome}"
                    + (" (stopped)" if report.stopped else "")
                    + f", {report.steps} steps, reward {report.reward:+.1f}"
                )
                live.refresh()
                wallclock.sleep(min(1.0, 0.25 / config.speed))
        completed = True
    except KeyboardInterrupt:
        interrupted = True
        with contextlib.suppress(Exception):  # the policy must still be saved below
            session.settle()  # what was said while the robot waited goes into the record
    except Exception as exc:  # recorded as failed, then reported as it is
        failure = exc
        raise
    finally:
        watched.close()
        env.close()
        session_id = getattr(recorder, "session_id", None)
        if own_recorder and recorder is not None:
            recorder.close(interrupted=interrupted or not completed, failed=failure)
    saved = None
    if config.out is not None:
        with stops_held(then_stop=False):  # stopping already: a second Ctrl-C waits for it
            saved = _save_taught(config, env_name, learner.table, task, len(reports))
    return TeachResult(learner.table, task, reports, saved, session_id, interrupted)


def _save_taught(
    config: TeachConfig, env_name: str, table: Any, task: Task, episodes: int
) -> Path | None:
    """Save the policy taught so far to ``config.out`` (after every episode and at the end);
    None, and nothing written, while it holds no r-state (stopped before the robot moved)."""
    from teachrl.storage.policies import save_policy

    if config.out is None or not len(table):
        return None
    before = config.resumed
    taught_from = str(config.policy) if config.policy else f"{config.demos} demos"
    meta = {
        "condition": "teach",
        "env": env_name,
        "seed": config.seed,
        "episodes": int(before.get("episodes") or 0) + episodes,
        "taught_from": before.get("taught_from", taught_from),
        "task_options": config.task_options,
    }
    return save_policy(config.out, table, task, meta)
