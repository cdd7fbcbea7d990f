"""Demonstrations by keys: ``teachrl demos record``.

The person drives the robot with the vocabulary's command keys, one primitive step per key press
(:class:`teachrl.session.teleoperation.Teleoperation`), while :class:`RecordView` shows the
state; each episode is kept as a demonstration and the set is saved as a Minari dataset.
"""

from __future__ import annotations

import time as wallclock
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console
from rich.live import Live

from teachrl.core.demonstrations import Trace
from teachrl.core.relational import RAction
from teachrl.core.vocabulary import MeaningKind
from teachrl.errors import UserError
from teachrl.session.panels import RecordView
from teachrl.session.teleoperation import Teleoperation
from teachrl.storage.vocabulary import load_vocabulary
from teachrl.tasks import Task, get_task, make_limited_env
from teachrl.tasks.base import env_control_period
from teachrl.teachers.keyboard import KeyboardTeacher
from teachrl.teachers.protocol import StepView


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


def record_demonstrations(
    config: RecordConfig, console: Console | None = None, keyboard: KeyboardTeacher | None = None
) -> tuple[Path | None, list[Trace]]:
    """Let a person demonstrate ``config.count`` times by keys; save the traces as a dataset.

    Each command key (or typed command) is one primitive step: the task instantiates the
    r-action in the current frame. "stop" ends a demonstration early, "undo" starts it again.
    Returns the dataset directory (None when nothing was recorded) and the traces.
    """
    from teachrl.storage.datasets import frame_codec, save_demonstrations

    console = console or Console()
    if config.out.exists():
        raise UserError(f"{config.out} already exists; choose another directory or remove it")
    task = get_task(config.task, **config.task_options)
    env_name = config.env or task.default_env
    if env_name not in task.envs:
        raise UserError(
            f"task {task.name} has no environment {env_name!r}; choose from {', '.join(task.envs)}"
        )
    vocabulary = load_vocabulary(config.vocabulary, task)
    if not any(m.kind is MeaningKind.COMMAND for m in vocabulary):
        # A task without a vocabulary of its own gets the shipped one's commands that are its
        # r-actions: none, for a task whose r-actions are all its own.
        where = config.vocabulary or f"task {task.name}'s vocabulary"
        names = ", ".join(str(a.atom) for a in task.actions)
        raise UserError(
            f"{where}: no command for any of the r-actions ({names}), so no key could move the "
            "robot; add entries of kind command with their keys (docs/feedback.md), and give "
            "the file with --vocabulary"
        )
    frame_codec(task.name)  # a task that cannot store its frames says so before the work
    unkeyed = [str(a.atom) for a in task.actions if not vocabulary.commands_for(a.atom)]
    if unkeyed:  # a demonstration that needs one of them can never finish: say so first
        console.print(
            f"[yellow]no phrase or key for {', '.join(unkeyed)}: a demonstration cannot use "
            f"{'it' if len(unkeyed) == 1 else 'them'}; add commands for them to the task's "
            "vocabulary file (docs/feedback.md)[/yellow]"
        )
    rng = np.random.default_rng(config.seed)
    env = make_limited_env(task, env_name, config.steps)
    period = env_control_period(env)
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


def _one_demonstration(
    task: Task,
    env: Any,
    rng: np.random.Generator,
    keyboard: KeyboardTeacher,
    view: RecordView,
    period: float,
) -> Trace | None:
    """One demonstration driven by keys; None when the person undid it."""
    demo = Teleoperation(task, env, rng, int(rng.integers(2**31)), period)
    view.steps, view.last = 0, ""
    view.frame_text = task.describe(demo.frame)
    view.rstate = str(task.predicates.rstate(demo.frame))
    while True:
        rstate = task.predicates.rstate(demo.frame)
        events = keyboard.poll(
            StepView(view.index, demo.steps, demo.time, demo.frame, rstate, None, 0.0)
        )
        if not events:
            wallclock.sleep(0.02)
            continue
        for event in events:
            what = demo.take(event)
            if what == "undo":
                view.status = "demonstration discarded; starting again"
                return None
            if what == "stop":
                return demo.trace("stopped")
            if what is None or event.meaning is None:
                continue
            view.steps = demo.steps
            view.last = str(RAction(event.meaning.command)) if event.meaning.command else ""
            view.frame_text = task.describe(demo.frame)
            view.rstate = str(task.predicates.rstate(demo.frame))
            if what == "ended":
                return demo.trace("ended")
