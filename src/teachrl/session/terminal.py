"""Teaching from a terminal: watch the robot try, type or say feedback, answer when it asks.

:func:`teach` is the plain function behind ``teachrl teach``: the robot runs episodes with its
current policy (a saved policy, or one seeded from demonstrations), paced so that a person can
follow it, while a live view shows the state, the r-state, the r-action chosen and why, the
rewards and the feedback heard. Keys and typed words (or, with ``voice``, speech) are feedback
events for the teaching loop; in an r-state it never met, the robot stops and asks which action
to take. The table learned is saved at the end, even when the person quits with Ctrl-C.

:func:`record_demonstrations` is the plain function behind ``teachrl demos record``: the person
drives the gripper with the same keys, one step per key press, and each episode is kept as a
demonstration.
"""

from __future__ import annotations

import time as wallclock
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console, Group
from rich.live import Live
from rich.panel import Panel
from rich.table import Table
from rich.text import Text

from teachrl.core.demos import Trace, tried_episodes
from teachrl.core.qtable import QTable
from teachrl.core.relational import Atom, RAction
from teachrl.core.rq import RQConfig, RQLearner
from teachrl.core.shaping import ShapingConfig
from teachrl.core.vocabulary import MeaningKind, Vocabulary, VocabularyError
from teachrl.errors import UserError
from teachrl.session.loop import EpisodeReport, LoopConfig, StepReport, TeachingSession
from teachrl.tasks import Task, get_task, make_env
from teachrl.teachers.keyboard import KeyboardTeacher
from teachrl.teachers.protocol import (
    TEACHING_SPEED,
    BaseFeedbackSource,
    FeedbackEvent,
    FeedbackSource,
    StepView,
)

ASK_TEXT = "I don't know what to do here: which action?"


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
    store: Path | None = None
    """Session records database (default: the user's data directory)."""
    record: bool = True
    """Write session records."""
    speed: float = TEACHING_SPEED
    """Robot seconds per wall second: below 1 the robot is slowed down so a person can react."""
    steps: int | None = None
    """Longest episode in steps (the environment's default when None)."""
    seed: int = 0
    """Seed of the tasks and of the robot's choices."""
    ask_timeout: float | None = 60.0
    """Wall seconds to wait for an answer when the robot asks (None: forever)."""
    rq: RQConfig = field(default_factory=RQConfig)
    """rQ-learning hyper-parameters."""

    def __post_init__(self) -> None:
        if self.episodes < 1:
            raise UserError("--episodes must be at least 1")
        if not 0 < self.speed <= 100:
            raise UserError("--speed must be in (0, 100] (robot seconds per wall second)")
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


def load_vocabulary_or_fail(path: Path | None) -> Vocabulary:
    """The vocabulary, with a malformed file as a one-line :class:`UserError`."""
    from teachrl.storage.vocabulary import load_vocabulary

    try:
        return load_vocabulary(path)
    except VocabularyError as exc:
        raise UserError(str(exc)) from None


def key_help(vocabulary: Vocabulary) -> str:
    """One line naming every bound key: ``w forward · s backward · ...``."""
    return "  ".join(f"{m.key} {m.phrase}" for m in vocabulary if m.key is not None)


def describe_event(event: FeedbackEvent) -> Text:
    """How the live view shows a feedback event."""
    if event.meaning is None:
        return Text(f"'{event.text}' is not in the vocabulary", style="red")
    style = {"qualifier": "cyan", "command": "green", "control": "magenta"}[event.meaning.kind]
    said = event.text
    if event.extra.get("input") == "key" and event.meaning.phrase != event.text:
        said = f"{event.text} ({event.meaning.phrase})"
    return Text(f"heard '{said}' -> {event.meaning.describe()}", style=style)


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
            self.heard.appendleft(
                Text(f"'{event.text}' cannot apply here: not done", style="yellow")
            )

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
            Text(f"heard '{heard.text}' -> {meaning}  ({heard.confidence:.0%} sure)", style="cyan")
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
            grid.add_row("r-action", f"{action}  ({r.how})")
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
        if self.status:
            parts.append(Text(self.status, style="bold"))
        parts.append(Text("keys: " + key_help(self.vocabulary), style="dim"))
        parts.append(Text("type a phrase: / then the words, Enter.  Ctrl-C quits.", style="dim"))
        return Panel(Group(*parts), title="teachrl teach", border_style="blue")


class _Watched(BaseFeedbackSource):
    """A teacher wrapper that tells the view when the robot is asking (any teacher may answer)."""

    name = "terminal"

    def __init__(self, inner: FeedbackSource, view: TeachView, refresh: Callable[[], None]) -> None:
        self.inner = inner
        self.view = view
        self.refresh = refresh
        self.extra: list[FeedbackSource] = []
        """More sources polled along with ``inner`` (the keyboard, beside the microphone)."""

    def open(self) -> None:
        self.inner.open()
        for s in self.extra:
            s.open()

    def close(self) -> None:
        for s in self.extra:
            s.close()
        self.inner.close()

    def poll(self, view: StepView) -> list[FeedbackEvent]:
        events = list(self.inner.poll(view))
        for s in self.extra:
            events.extend(s.poll(view))
        return events

    def ask(self, view: StepView, options: list[Atom]) -> Atom | None:
        self.view.asking = True
        self.refresh()
        try:
            return self.inner.ask(view, options)
        finally:
            self.view.asking = False


def _speech_teacher(
    vocabulary: Vocabulary, on_heard: Callable[[Any], None], speaker: Path | None = None
) -> Any:
    # The speech extra; its errors are UserErrors.
    from teachrl.speech.adaptation import AdaptationConfig
    from teachrl.speech.recognizer import RecognizerConfig
    from teachrl.teachers.speech import SpeechTeacher

    config = RecognizerConfig(adaptation=AdaptationConfig(profile=speaker))
    return SpeechTeacher(vocabulary, on_heard=on_heard, config=config)


def starting_table(config: TeachConfig, task: Task, rng: np.random.Generator) -> RQLearner:
    """The robot's knowledge at the start: a saved policy, or scripted demonstrations."""
    if config.policy is not None:
        from teachrl.storage.policies import load_policy

        table, _ = load_policy(config.policy, task)
        return RQLearner(config.rq, table)
    learner = RQLearner(config.rq)
    if config.demos:
        env = make_env(task, task.simulator)
        try:
            traces = task.demonstrate(env, config.demos, rng)
        finally:
            env.close()
        learner.seed(tried_episodes(traces, task, config.rq.gamma))
    return learner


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
    vocabulary = load_vocabulary_or_fail(config.vocabulary or task.vocabulary)
    seeds = np.random.SeedSequence(config.seed).spawn(3)
    demo_rng, learn_rng, task_rng = (np.random.default_rng(s) for s in seeds)
    learner = starting_table(config, task, demo_rng)
    env_options = {} if config.steps is None else {"max_episode_steps": config.steps}
    env = make_env(task, env_name, **env_options)

    keyboard = KeyboardTeacher(vocabulary, time_scale=config.speed, ask_timeout=config.ask_timeout)
    view = TeachView(task, vocabulary, config.episodes, lambda: keyboard.typing)
    keyboard.on_heard = view.on_heard
    live = Live(view, console=console, refresh_per_second=12, auto_refresh=True)
    if teacher is None:
        if config.voice:
            inner: FeedbackSource = _speech_teacher(vocabulary, view.on_recognition, config.speaker)
            watched = _Watched(inner, view, live.refresh)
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

    loop = LoopConfig(shaping=ShapingConfig().at_speed(config.speed))
    session: TeachingSession

    def on_step(report: StepReport) -> None:
        if recorder is not None:
            recorder.on_step(report)
        view.on_step(report, session)

    session = TeachingSession(task, env, learner, learn_rng, watched, loop, on_step=on_step)
    reports: list[EpisodeReport] = []
    interrupted = False
    try:
        watched.open()
        with live:
            for n in range(config.episodes):
                session.begin(seed=int(task_rng.integers(2**31)))
                view.begin(n, session)
                base_wall, base_time = wallclock.monotonic(), 0.0
                while not session.done:
                    session.step()
                    # Pace robot time at `speed` x wall time; after a wait (asking), start over.
                    target = base_wall + (session.time - base_time) / config.speed
                    now = wallclock.monotonic()
                    if now > target + 0.5:
                        base_wall, base_time = now, session.time
                    elif target > now:
                        wallclock.sleep(target - now)
                session.end_episode()
                report = session.report()
                reports.append(report)
                view.results.append(report)
                if recorder is not None:
                    recorder.on_episode(report)
                view.status = (
                    f"episode {n + 1}: {report.outcome}"
                    + (" (stopped)" if report.stopped else "")
                    + f", {report.steps} steps, reward {report.reward:+.1f}"
                )
                live.refresh()
                wallclock.sleep(min(1.0, 0.25 / config.speed))
    except KeyboardInterrupt:
        interrupted = True
    finally:
        watched.close()
        env.close()
        session_id = getattr(recorder, "session_id", None)
        if own_recorder and recorder is not None:
            recorder.close()
    saved = None
    if config.out is not None:
        from teachrl.storage.policies import save_policy

        meta = {
            "condition": "teach",
            "env": env_name,
            "seed": config.seed,
            "episodes": len(reports),
            "taught_from": str(config.policy) if config.policy else f"{config.demos} demos",
        }
        saved = save_policy(config.out, learner.table, task, meta)
    return TeachResult(learner.table, task, reports, saved, session_id, interrupted)


def summary(result: TeachResult) -> Table:
    """One row per episode taught: outcome, steps, reward, interventions."""
    table = Table(title="teaching session")
    for column in ("episode", "outcome", "steps", "reward", "feedback", "asked"):
        table.add_column(column)
    for r in result.episodes:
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


# -- demonstrations by keys -------------------------------------------------------------------
@dataclass(frozen=True)
class RecordConfig:
    """What ``teachrl demos record`` does."""

    env: str | None = None
    """Environment to demonstrate on (None: the task's default)."""
    task: str = "pickplace"
    """Task name."""
    task_options: dict[str, Any] = field(default_factory=dict)
    """Options of the task (navigation: ``{"rooms": "plain"}``)."""
    out: Path = Path("demos")
    """Dataset directory to create."""
    count: int = 3
    """Demonstrations to record."""
    steps: int | None = None
    """Longest demonstration in steps (the environment's default when None)."""
    vocabulary: Path | None = None
    """A vocabulary file (its command keys drive the robot; default: the task's own)."""
    seed: int = 0
    """Seed of the tasks."""

    def __post_init__(self) -> None:
        if self.count < 1:
            raise UserError("--count must be at least 1")
        if self.steps is not None and self.steps < 1:
            raise UserError("--steps must be at least 1")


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


def record_demonstrations(
    config: RecordConfig, console: Console | None = None, keyboard: KeyboardTeacher | None = None
) -> tuple[Path | None, list[Trace]]:
    """Let a person demonstrate ``config.count`` times by keys; save the traces as a dataset.

    Each command key (or typed command) is one primitive step: the task instantiates the
    r-action in the current frame. "stop" ends a demonstration early, "undo" starts it again.
    Returns the dataset directory (None when nothing was recorded) and the traces.
    """
    from teachrl.storage.demos import save_demonstrations

    console = console or Console()
    if config.out.exists():
        raise UserError(f"{config.out} already exists; choose another directory or remove it")
    task = get_task(config.task, **config.task_options)
    env_name = config.env or task.default_env
    if env_name not in task.envs:
        raise UserError(
            f"task {task.name} has no environment {env_name!r}; choose from {', '.join(task.envs)}"
        )
    vocabulary = load_vocabulary_or_fail(config.vocabulary or task.vocabulary)
    rng = np.random.default_rng(config.seed)
    env_options = {} if config.steps is None else {"max_episode_steps": config.steps}
    env = make_env(task, env_name, **env_options)
    period = _period(env)
    keyboard = keyboard or KeyboardTeacher(vocabulary)
    view = RecordView(task, vocabulary, config.count, lambda: keyboard.typing)
    keyboard.on_heard = view.on_heard
    traces: list[Trace] = []
    try:
        keyboard.open()
        with Live(view, console=console, refresh_per_second=12, auto_refresh=True) as live:
            while len(traces) < config.count:
                view.index = len(traces)
                trace = _one_demonstration(task, env, rng, keyboard, view, period)
                if trace is not None and len(trace) > 0:
                    traces.append(trace)
                    view.status = f"demonstration {len(traces)} kept: {len(trace)} steps, " + (
                        "success" if trace.meta.get("success") else "not finished"
                    )
                live.refresh()
    except KeyboardInterrupt:
        pass
    finally:
        keyboard.close()
        env.close()
    if not traces:
        return None, []
    meta = {"demonstrator": "keyboard", "seed": config.seed, "count": len(traces)}
    return save_demonstrations(config.out, traces, task.name, env_name, meta=meta), traces


def _period(env: Any) -> float:
    base = env.unwrapped
    for name in ("control_period", "dt"):
        value = getattr(base, name, None)
        if isinstance(value, (int, float)) and value > 0:
            return float(value)
    return 0.04


def _one_demonstration(
    task: Task,
    env: Any,
    rng: np.random.Generator,
    keyboard: KeyboardTeacher,
    view: RecordView,
    period: float,
) -> Trace | None:
    """One demonstration driven by keys; None when the person undid it."""
    obs, _ = env.reset(seed=int(rng.integers(2**31)))
    frame = task.frame(obs, 0.0)
    frames, times = [frame], [0.0]
    actions: list[np.ndarray] = []
    success = False
    view.steps, view.last = 0, ""
    view.frame_text = task.describe(frame)
    view.rstate = str(task.predicates.rstate(frame))
    while True:
        t = len(actions) * period
        rstate = task.predicates.rstate(frame)
        events = keyboard.poll(StepView(view.index, len(actions), t, frame, rstate, None, 0.0))
        if not events:
            wallclock.sleep(0.02)
            continue
        for event in events:
            meaning = event.meaning
            if meaning is None:
                continue
            if meaning.kind is MeaningKind.CONTROL:
                if meaning.control == "undo":
                    view.status = "demonstration discarded; starting again"
                    return None
                return _trace(frames, actions, times, success, "stopped")
            if meaning.kind is not MeaningKind.COMMAND or meaning.command is None:
                continue
            command = task.instantiate(meaning.command, frame, rng)
            obs, _, terminated, truncated, info = env.step(command.astype(np.float32))
            t = len(actions) * period + period
            frame = task.frame(obs, t)
            frames.append(frame)
            actions.append(command)
            times.append(t)
            view.steps = len(actions)
            view.last = str(RAction(meaning.command))
            view.frame_text = task.describe(frame)
            view.rstate = str(task.predicates.rstate(frame))
            if terminated or truncated:
                success = bool(info.get("is_success", terminated))
                return _trace(frames, actions, times, success, "ended")


def _trace(
    frames: list[Any], actions: list[np.ndarray], times: list[float], success: bool, how: str
) -> Trace:
    return Trace(list(frames), list(actions), list(times), meta={"success": success, "end": how})
