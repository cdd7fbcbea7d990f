"""The console's worker: the one teaching loop, in its own thread, watched by the web server.

:class:`ConsoleWorker` owns the robot (environment, learner, :class:`TeachingSession`, session
record) and runs it in a thread of its own, so nothing a browser does (a slow tab, a dropped
connection) slows the robot: the web server only queues feedback on the
:class:`~teachrl.teachers.console.ConsoleTeacher` and asks the worker for work between steps
(:meth:`ConsoleWorker.call`). The worker tells the world what happened through a
:class:`~teachrl.console.hub.Hub` (JSON messages), which fans it out to every tab. It never
renders: it hands copies of the robot's state (the task's live view captures them) to a
:class:`~teachrl.console.pictures.FrameRenderer`, whose thread renders the pictures and gives
them to the hub.

The robot clock is the loop's (motion at the teaching speed, plus waits), held to the wall clock
by a :class:`~teachrl.session.loop.WallPacer`; while paused the robot stands still for its
teacher, and that is robot time (``add_wait(..., "pause")``). Feedback is committed to the SQLite
record before the page is told it was applied.
"""

from __future__ import annotations

import concurrent.futures
import queue
import threading
import time as wallclock
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from teachrl.console.pictures import FrameRenderer
from teachrl.core.demonstrations import Trace, tried_episodes
from teachrl.core.relational import parse_atom
from teachrl.core.rq import RQConfig, RQLearner
from teachrl.core.shaping import Credit
from teachrl.core.vocabulary import Meaning, MeaningKind, Vocabulary
from teachrl.errors import UserError
from teachrl.session.conditions import get_condition
from teachrl.session.loop import (
    EpisodeReport,
    LoopConfig,
    StepReport,
    TeachingSession,
    WallPacer,
    env_control_period,
)
from teachrl.session.teleoperation import Teleoperation
from teachrl.session.training import practice, starting_learner
from teachrl.tasks import Task, get_task, make_env
from teachrl.tasks.base import DrawnView, LiveView
from teachrl.teachers.console import ConsoleTeacher, Question
from teachrl.teachers.protocol import TEACHING_SPEED, FeedbackEvent, StepView

T = TypeVar("T")

TOP_RULES = 12
"""Rules of the policy the page lists (best Q first)."""
LEAVE_FOR_DEMO = "record a demonstration"
"""The record's text of the "stop" that ends an episode left for a demonstration."""


@dataclass(frozen=True)
class ConsoleConfig:
    """What ``teachrl console`` runs (shared by the CLI and the tests)."""

    task: str = "pickplace"
    """Task name."""
    env: str | None = None
    """The task's environment (pick-and-place: ``kinematic`` or ``fetch``; navigation:
    ``irsim`` or ``practice``); None: the task's default."""
    condition: str = "hd-rl-fb"
    """Which of the paper's ingredients: demonstrations first (``hd-*``), practice in the
    simulator before the first episode and between them (``*-s-*``); the console's feedback is
    always on."""
    policy: Path | None = None
    """Start from this saved policy instead of demonstrations."""
    demos: int = 5
    """Scripted demonstrations to start from (conditions with demonstrations, no policy)."""
    demos_from: Path | None = None
    """A saved demonstration dataset to start from instead of scripted ones."""
    vocabulary: Path | None = None
    """Vocabulary file (default: the task's own, else the shipped English one)."""
    store: Path | None = None
    """Session records database (default: the user's data directory)."""
    record: bool = True
    """Record the session (in ``store``); False: keep no record."""
    speed: float = TEACHING_SPEED
    """The robot clock's speed (the teaching speed); the page changes it per episode."""
    seed: int = 0
    """Seed of the tasks and of the robot's choices."""
    ask_timeout: float = 60.0
    """Wall seconds the robot waits for an answer when it asks."""
    fps: float = 15.0
    """Most pictures per second rendered for the live view."""
    image_height: int = 240
    """Height of the live view's pictures, in pixels (a task's drawing may keep its own size:
    the navigation top view is 360 x 360)."""
    simulation_seconds: float = 4.0
    """With simulation: practice per episode, in simulated robot seconds."""
    start: bool = True
    """Begin episodes at once (else wait for the page's start)."""
    episodes: int | None = None
    """Stop starting episodes after this many (None: until stopped)."""
    demos_dir: Path | None = None
    """Where demonstrations recorded at the console are saved (default: beside the store)."""
    out: Path | None = None
    """Save the policy taught here to this file after every episode and at the end, as
    ``teach --out`` does (None: only the page's download keeps it)."""
    rq: RQConfig = field(default_factory=RQConfig)
    """rQ-learning hyper-parameters."""

    def __post_init__(self) -> None:
        get_condition(self.condition)
        if not 0 < self.speed <= 100:
            raise UserError("--speed must be in (0, 100] (the robot clock's speed)")
        if self.ask_timeout <= 0:
            raise UserError("--ask-timeout must be > 0")
        if not 1 <= self.fps <= 60:
            raise UserError("--fps must be between 1 and 60")
        if not 64 <= self.image_height <= 1080:
            raise UserError("the picture height must be between 64 and 1080 pixels")
        if self.demos < 0:
            raise UserError("--demos must be >= 0")
        if self.episodes is not None and self.episodes < 1:
            raise UserError("--episodes must be at least 1")


def event_entry(event: FeedbackEvent) -> dict[str, Any]:
    """What the page's timeline shows of any feedback event, whatever it became."""
    return {
        "id": event.extra.get("console_id"),
        "text": event.text,
        "input": event.extra.get("input", event.source),
        "source": event.source,
        "time": round(event.time, 3),
        "confidence": round(event.confidence, 3),
    }


def event_outcomes(report: StepReport, learning: bool) -> list[dict[str, Any]]:
    """What each feedback event of a step became: reward, command, refused, undone, stop.

    The loop handles a step's events in order: each qualifier (while learning) makes one credit,
    then each undo hands back the credit it cancelled, so the credits past the qualifiers' are
    the undos', in order.
    """
    credits: list[Credit] = list(report.credits)
    qualifiers = sum(
        1
        for e in report.events
        if learning and e.meaning is not None and e.meaning.kind is MeaningKind.QUALIFIER
    )
    fresh, undone = credits[:qualifiers], credits[qualifiers:]
    out = []
    for event in report.events:
        meaning = event.meaning
        entry = {**event_entry(event), "episode": report.episode, "step": report.step}
        if meaning is None:
            entry.update(kind="unknown", outcome="unknown")
        elif meaning.kind is MeaningKind.QUALIFIER:
            credit = fresh.pop(0) if learning and fresh else None
            entry.update(
                kind="qualifier",
                outcome="reward" if credit is not None else "ignored",
                reward=round(credit.reward, 3) if credit is not None else 0.0,
                credited=len(credit.changes) if credit is not None else 0,
            )
        elif meaning.kind is MeaningKind.COMMAND:
            refused = any(event is r for r in report.refused)
            entry.update(
                kind="command",
                outcome="refused" if refused else "command",
                command=str(meaning.command),
            )
        elif meaning.control == "undo":
            credit = undone.pop(0) if undone else None
            entry.update(
                kind="control",
                outcome="undone" if credit is not None else "nothing to undo",
                reward=round(-credit.reward, 3) if credit is not None else 0.0,
            )
        else:
            entry.update(kind="control", outcome="stop")
        out.append(entry)
    return out


class ConsoleWorker:
    """The robot, its learning and its record, in a thread of its own.

    Args:
        config: what to run.
        hub: where messages and pictures go (None: nowhere, for tests of the worker alone).
        teacher: the console teacher (default: one over the configured vocabulary).
        recorder: a ready session recorder (default: one on ``config.store``); False: none.
    """

    def __init__(
        self,
        config: ConsoleConfig,
        hub: Any = None,
        teacher: ConsoleTeacher | None = None,
        recorder: Any = None,
    ) -> None:
        from teachrl.storage.vocabulary import load_vocabulary

        self.config = config
        self.hub = hub
        self.task: Task = get_task(config.task)
        self.env_name: str = config.env or self.task.default_env
        """The environment the robot runs in."""
        if self.env_name not in self.task.envs:
            raise UserError(
                f"task {self.task.name} has no environment {self.env_name!r}; "
                f"choose from {', '.join(self.task.envs)}"
            )
        self.condition = get_condition(config.condition)
        self.vocabulary_path: Path | None = config.vocabulary or self.task.vocabulary
        """The vocabulary file (None: the shipped English one)."""
        self.vocabulary: Vocabulary = load_vocabulary(self.vocabulary_path, self.task)
        self._wake = threading.Event()
        self.teacher = teacher or ConsoleTeacher(self.vocabulary, config.ask_timeout)
        self.teacher.on_ask = self._on_ask
        self.teacher.while_asking = self._service
        self.teacher.on_given = self._wake.set
        self._recorder_arg = recorder
        self.recorder: Any = None
        seeds = np.random.SeedSequence(config.seed).spawn(4)
        self._demo_rng, self._learn_rng, self._task_rng, self._sim_rng = (
            np.random.default_rng(s) for s in seeds
        )
        self.learner = self._starting_learner()
        self.session: TeachingSession | None = None
        self.speed = config.speed
        self.running = config.start
        self.paused = False
        self.mode = "learn"
        """``learn`` (episodes with feedback) or ``demo`` (the person drives: a demonstration)."""
        self.curve: list[dict[str, Any]] = []
        self.robot_time = 0.0
        """Robot seconds of every finished episode."""
        self._waits: dict[str, float] = {}
        """Robot seconds every finished episode stood still for its teacher, by reason."""
        self._counted = -1
        """The last episode counted in ``_waits``."""
        self.last_step: dict[str, Any] = {}
        self.demonstrations: list[Trace] = []
        self.demo_steps = 0
        self.session_id: int | None = None
        self.error: str | None = None
        self._steps_wanted = 0
        self._calls: queue.Queue[tuple[Callable[[], Any], concurrent.futures.Future[Any]]] = (
            queue.Queue()
        )
        self._quit = threading.Event()
        self._thread: threading.Thread | None = None
        self._dirty = True
        self._ready = threading.Event()
        self._captured: list[Any] = []
        """States the live view captured while the robot moved within the step in progress."""
        self._demo: Teleoperation | None = None
        self.pictures: FrameRenderer | None = None

    @property
    def frames(self) -> int:
        """Pictures rendered so far."""
        return self.pictures.rendered if self.pictures is not None else 0

    # -- the starting policy ---------------------------------------------------------------
    def _starting_learner(self) -> RQLearner:
        config = self.config
        demonstrated = self.condition.demonstrations
        return starting_learner(
            self.task,
            config.rq,
            self._demo_rng,
            config.policy,
            config.demos if demonstrated else 0,
            config.demos_from if demonstrated else None,
            self.condition.learner,
        )

    # -- life cycle (any thread) -----------------------------------------------------------
    def start(self, timeout: float = 120.0) -> None:
        """Start the worker thread; return once the robot is ready (its first picture).

        Raises:
            UserError: the environment or the record could not be opened.
        """
        self._thread = threading.Thread(target=self._main, name="teachrl-console", daemon=True)
        self._thread.start()
        self._ready.wait(timeout)
        if self.error is not None:
            raise UserError(self.error)

    def stop(self, timeout: float = 10.0) -> None:
        """Stop the worker (the episode in progress is abandoned) and close the record."""
        self._quit.set()
        self._wake.set()
        self.teacher.close()
        if self._thread is not None:
            self._thread.join(timeout)
            self._thread = None

    def call(self, fn: Callable[[], T]) -> concurrent.futures.Future[T]:
        """Run ``fn`` in the worker thread between steps; its result comes in the future."""
        future: concurrent.futures.Future[T] = concurrent.futures.Future()
        self._calls.put((fn, future))
        self._wake.set()
        return future

    # -- controls (any thread; the worker acts on them at its next step) -------------------
    def set_running(self, running: bool) -> None:
        """Start (True) or stop (False) beginning new episodes."""
        self.running = running
        self._wake.set()

    def set_paused(self, paused: bool) -> None:
        """Pause (the robot stands still, robot time goes on) or resume."""
        self.paused = paused
        self._wake.set()

    def step_once(self) -> None:
        """While paused: let the robot take one step."""
        self._steps_wanted += 1
        self._wake.set()

    def set_speed(self, speed: float) -> None:
        """The robot clock's speed for the next episodes (an episode keeps its own).

        Raises:
            ValueError: outside (0, 100].
        """
        if not 0 < speed <= 100:
            raise ValueError("speed must be in (0, 100]")
        self.speed = float(speed)
        self._publish({"type": "control", **self.controls()})

    def controls(self) -> dict[str, Any]:
        """The control state the page shows."""
        return {
            "running": self.running,
            "paused": self.paused,
            "speed": self.speed,
            "mode": self.mode,
        }

    def waited(self, reason: str) -> float:
        """Robot seconds the robot has stood still for its teacher so far (``answer``:
        waiting for answers; ``pause``: paused), this episode included."""
        session = self.session
        now = 0.0
        if session is not None and session.episode != self._counted:
            now = session.report().waits.get(reason, 0.0)
        return self._waits.get(reason, 0.0) + float(now)

    # -- what the page shows ---------------------------------------------------------------
    def state(self) -> dict[str, Any]:
        """The snapshot ``GET /api/state`` returns (safe from any thread)."""
        session = self.session
        done = [c["success"] for c in self.curve]
        recent = done[-20:]
        question = self.teacher.question
        return {
            "task": self.task.name,
            "env": self.env_name,
            "condition": self.condition.name,
            "session_id": self.session_id,
            "episode": session.episode if session is not None else -1,
            "step": self.last_step.get("step", 0),
            # Where the robot is now (what the last step led to), as the live page shows it;
            # the rule is the one that took it there.
            "rstate": self.last_step.get("next_rstate", self.last_step.get("rstate", "")),
            "rule": self.last_step.get("rule", ""),
            "how": self.last_step.get("how", ""),
            "episode_time": self.last_step.get("time", 0.0),
            "robot_time": round(self.robot_time + self.last_step.get("time", 0.0), 3),
            "episodes": len(done),
            "success_rate": float(np.mean(done)) if done else None,
            "recent_success_rate": float(np.mean(recent)) if recent else None,
            "question": _question_dict(question) if question is not None else None,
            "demonstrations": len(self.demonstrations),
            "demo_steps": self.demo_steps,
            "frames": self.frames,
            "frame": self.last_step.get("frame", {}),
            "error": self.error,
            "view_error": self.pictures.error if self.pictures is not None else None,
            **self.controls(),
        }

    def rules(self, count: int = TOP_RULES) -> list[dict[str, Any]]:
        """The policy's best rules (worker thread only)."""
        return [
            {"rule": f"If {r.rstate} Then {r.raction}", "q": round(r.q, 3), "shown": r.shown}
            for r in self.learner.table.rules()[:count]
        ]

    def _policy_meta(self) -> dict[str, Any]:
        return {
            "condition": self.condition.name,
            "env": self.env_name,
            "seed": self.config.seed,
            "episodes": len(self.curve),
            "taught_from": "teachrl console",
            "session": self.session_id,
        }

    def policy_document(self) -> dict[str, Any]:
        """The learned policy as the JSON document ``save_policy`` writes (worker thread only)."""
        from teachrl.storage.policies import policy_document

        return policy_document(self.learner.table, self.task, self._policy_meta())

    def save_out(self) -> Path | None:
        """Write the policy so far to :attr:`ConsoleConfig.out` (worker thread, or after it
        ended); None when there is none to write to."""
        from teachrl.storage.policies import save_policy

        if self.config.out is None or not len(self.learner.table):  # nothing learned yet
            return None
        return save_policy(self.config.out, self.learner.table, self.task, self._policy_meta())

    # -- the thread ------------------------------------------------------------------------
    def _main(self) -> None:
        try:
            self._open()
        except Exception as exc:  # reported to start(), which raises it as a UserError
            self.error = str(exc)
            self._ready.set()
            return
        failure: Exception | None = None
        try:
            self._run()
        except Exception as exc:  # kept for the page: a thread cannot raise to the server
            failure = exc
            self.error = f"the robot stopped: {type(exc).__name__}: {exc}"
            self._publish({"type": "error", "message": self.error})
            raise
        finally:
            self._close(failure)

    def _open(self) -> None:
        config = self.config
        name = self.env_name
        self.env = make_env(self.task, name, **self.task.video_options(name))
        if self.env.has_wrapper_attr("on_control"):
            # Feedback taken between the control steps of a primitive, not only where it ends.
            self.env.set_wrapper_attr("on_control", self._take_feedback)
        live = getattr(self.task, "live_view", None)
        view: LiveView = (
            live(self.env, config.image_height) if live is not None else DrawnView(self.task.draw)
        )
        view.on_motion(self._captured.append)
        self.view = view
        self.pictures = FrameRenderer(view, config.fps, self._frame, self._view_failed).start()
        loop = LoopConfig(speed=self.speed)
        self.session = TeachingSession(
            self.task,
            self.env,
            self.learner,
            self._learn_rng,
            self.teacher,
            loop,
            on_step=self._on_step,
        )
        self.sim_session: TeachingSession | None = None
        if self.condition.simulation:
            self.sim_env = make_env(self.task, self.task.simulator)
            self.sim_session = TeachingSession(
                self.task, self.sim_env, self.learner, self._sim_rng, None, LoopConfig()
            )
            if config.policy is None and len(self.learner.table) and self.task.practice_first:
                # As in learn(): practice after the demonstrations, before the first episode.
                practice(self.sim_session, self.task.practice_first)
        if self._recorder_arg is None and config.record:
            from teachrl.storage.sessions import SessionRecorder

            self.recorder = SessionRecorder(
                config.store,
                {
                    "command": "console",
                    "task": self.task.name,
                    "condition": config.condition,
                    "env": self.env_name,
                    "seed": config.seed,
                    "speed": config.speed,
                    "policy": str(config.policy) if config.policy else None,
                    "demos": config.demos if config.policy is None else 0,
                },
            )
        elif self._recorder_arg not in (None, False):
            self.recorder = self._recorder_arg
        self.session_id = getattr(self.recorder, "session_id", None)
        self.teacher.open()
        self.session.begin(seed=self._next_seed())
        self._at_begin()
        self._render(force=True)
        self._publish({"type": "episode", "point": None, "rules": self.rules()})
        self._ready.set()

    def _close(self, failure: Exception | None = None) -> None:
        self.save_out()  # what practice or demonstrations taught since the last episode
        self.teacher.close()
        if self.pictures is not None:
            self.pictures.stop()
        if self.recorder is not None and self._recorder_arg is None:
            self.recorder.close(failed=failure)  # listed failed when an error stopped the robot
        self.env.close()
        if self.sim_session is not None:
            self.sim_env.close()

    def _next_seed(self) -> int:
        return int(self._task_rng.integers(2**31))

    def _run(self) -> None:
        assert self.session is not None
        session = self.session
        started = 0
        first = True
        while not self._quit.is_set():
            self._service()
            if self.mode == "demo":
                self._demonstrate()
                first = False
                continue
            if not self.running or (
                self.config.episodes is not None and started >= self.config.episodes
            ):
                self._idle(0.05)
                continue
            session.config = replace(session.config, speed=self.speed)
            if not first:
                session.begin(seed=self._next_seed())
            first = False
            self._at_begin()
            started += 1
            self._publish({"type": "episode_start", "episode": session.episode, **self.controls()})
            pacer = WallPacer()
            pacer.rebase(session)
            while not session.done and not self._quit.is_set() and self.mode == "learn":
                self._hold(pacer)
                if self._quit.is_set():
                    return
                if self.mode != "learn":  # left while paused: not one step more
                    break
                self._captured.clear()
                session.step()
                self._dirty = True
                self._play(pacer.delay(session))
            if self._quit.is_set():
                return
            if not session.done:  # left for a demonstration: the person stopped the episode
                session.give(self._leaving_event(session.time))
                session.step()  # what they gave before leaving goes with it (withdraw())
            self._finish_episode()

    def _at_begin(self) -> None:
        assert self.session is not None
        self.last_step = {
            "episode": self.session.episode,
            "step": 0,
            "time": 0.0,
            "rstate": str(self.session.rstate),
            "next_rstate": str(self.session.rstate),
            "rule": "",
            "how": "",
            "frame": _frame_numbers(self.session.frame),
        }
        self._dirty = True

    def _finish_episode(self) -> None:
        assert self.session is not None
        session = self.session
        session.end_episode()
        report = session.report()
        self.robot_time += report.robot_time
        for reason, seconds in report.waits.items():
            self._waits[reason] = self._waits.get(reason, 0.0) + seconds
        self._counted = session.episode
        if self.recorder is not None:
            self.recorder.on_episode(report)
        point = _curve_point(report, self.robot_time)
        self.curve.append(point)
        self.save_out()  # a checkpoint: a dying console keeps the episodes taught
        if self.sim_session is not None and self.config.simulation_seconds > 0:
            practice(self.sim_session, self.config.simulation_seconds)
        self.last_step = {**self.last_step, "time": 0.0}
        self._publish({"type": "episode", "point": point, "rules": self.rules()})

    def _hold(self, pacer: WallPacer) -> None:
        """While paused (and no single step asked for): stand still, counting robot time."""
        assert self.session is not None
        if not self.paused:
            return
        while self.paused and not self._quit.is_set() and self.mode == "learn":
            if self._steps_wanted > 0:
                self._steps_wanted -= 1
                break
            before = wallclock.monotonic()
            self._idle(0.05)
            self._take_feedback()  # judging what the robot did needs no motion
            self.session.add_wait(wallclock.monotonic() - before, "pause")
        pacer.rebase(self.session)

    def _idle(self, seconds: float) -> None:
        """Wait for something to do (a control, a call), rendering if anything changed."""
        self._wake.wait(seconds)
        self._wake.clear()
        self._service()
        self._render()

    def _take_feedback(self) -> None:
        """Credit waiting qualifiers now (a command waits for the next step)."""
        if self.teacher.pending and self.session is not None and self.mode == "learn":
            self.session.feedback()

    def _play(self, seconds: float) -> bool:
        """Wait ``seconds`` (the pacing) while the live view shows the step's motion spread over
        them, serving calls; cut short when feedback arrives, so it is applied at once (the view
        then jumps to where the step ended). True when cut short."""
        moved = list(self._captured)
        self._captured.clear()
        if moved and self.pictures is not None:
            self._dirty = False  # the last state is where the step ended
            self.pictures.play(moved, seconds)
        if self._wait(seconds):
            if moved and self.pictures is not None:
                self.pictures.show(moved[-1])
            return True
        return False

    def _wait(self, seconds: float) -> bool:
        """Wait ``seconds`` of wall time, serving calls and taking qualifiers the moment they
        arrive; cut short (True) when a command is waiting."""
        end = wallclock.monotonic() + seconds
        while True:
            self._service()
            self._render()
            self._take_feedback()
            if self.session is not None and self.session.has_pending and not self.paused:
                return True  # a command: act on it now
            left = end - wallclock.monotonic()
            if left <= 0:
                return False
            self._wake.wait(left)
            self._wake.clear()

    def _service(self) -> None:
        """Run the calls the web server queued."""
        while True:
            try:
                fn, future = self._calls.get_nowait()
            except queue.Empty:
                return
            if not future.set_running_or_notify_cancel():
                continue
            try:
                future.set_result(fn())
            except BaseException as exc:
                future.set_exception(exc)

    def _render(self, force: bool = False) -> None:
        """Have the live view show the robot now, when it moved (or ``force``)."""
        if self.pictures is None or not (force or self._dirty):
            return
        self._dirty = False
        if self._demo is not None:
            frame = self._demo.frame
        else:
            assert self.session is not None
            frame = self.session.frame
        self._captured.clear()
        self.pictures.show(self.view.capture(frame))

    def _frame(self, jpeg: bytes) -> None:
        """A picture from the renderer's thread, for every tab."""
        if self.hub is not None:
            self.hub.frame(jpeg)

    def _view_failed(self, message: str) -> None:
        # Also in the state (view_error): a page that opens later shows it where the picture is.
        self._publish({"type": "error", "message": message, "view": True})

    # -- observers (worker thread) ---------------------------------------------------------
    def _on_step(self, report: StepReport) -> None:
        if report.how == "feedback":  # qualifiers between steps: no motion to show
            self._record(report)
            for entry in event_outcomes(report, self.session.learn if self.session else True):
                self._publish({"type": "applied", **entry})
            return
        rstate = str(report.next_rstate)
        frame = self.session.frame if self.session is not None else {}
        self.last_step = {
            "episode": report.episode,
            "step": report.step,
            "time": round(report.time, 3),
            "rstate": str(report.rstate),
            "next_rstate": rstate,
            "raction": str(report.raction) if report.raction is not None else "",
            "rule": (
                f"If {report.rstate} Then {report.raction}" if report.raction is not None else ""
            ),
            "how": report.how,
            "reward_task": report.reward_task,
            "reward_user": round(report.reward_user, 3),
            "done": report.done,
            "success": report.success,
            "frame": _frame_numbers(frame),
        }
        applied = event_outcomes(report, self.session.learn if self.session else True)
        asked = report.how == "asked" and report.decided  # the step that asked, once
        given = self.teacher.last_answer if asked else None
        answer = None
        if given is not None:  # the answer is feedback too: into the record with the step's
            answer = FeedbackEvent(  # as heard: a spoken answer keeps its confidence
                report.time,
                given.text,
                given.meaning,
                self.teacher.name,
                given.confidence,
                given.intensity,
                extra={**given.extra, "input": given.how, "console_id": given.id},
            )
        self._record(report.with_answer(answer))
        self._publish({"type": "step", **self.last_step})
        for entry in applied:
            self._publish({"type": "applied", **entry})
        if asked and report.raction is not None:
            self._publish(
                {
                    "type": "applied",
                    "id": given.id if given is not None else None,
                    "text": given.text if given is not None else str(report.raction.atom),
                    "input": given.how if given is not None else "answer",
                    "kind": "command",
                    "outcome": "answer",
                    "command": str(report.raction.atom),
                    "episode": report.episode,
                    "step": report.step,
                    "time": round(report.time, 3),
                }
            )

    def _record(self, report: StepReport) -> None:
        if self.recorder is not None:
            self.recorder.on_step(report)
            if report.events:
                self.recorder.flush()  # on disk before the page shows it as applied

    def _on_ask(self, question: Question | None) -> None:
        if question is None:
            self._publish({"type": "question", "question": None})
            return
        self._render(force=True)
        self._publish({"type": "question", "question": _question_dict(question)})

    def _publish(self, message: dict[str, Any]) -> None:
        if self.hub is not None:
            self.hub.publish(message)

    # -- demonstrations --------------------------------------------------------------------
    def begin_demonstration(self) -> None:
        """Switch to demonstrating: the episode in progress ends as if the person had said
        "stop" (it is learned from and recorded), a question the robot is waiting on is
        withdrawn, and the person drives from their next command on."""
        self.teacher.withdraw()  # first: the worker may see the mode change at once
        self.mode = "demo"
        self._wake.set()

    def end_demonstrations(self) -> None:
        """Back to learning episodes (the demonstration in progress is discarded)."""
        self.teacher.withdraw(False)
        self.mode = "learn"
        self._wake.set()

    def _leaving_event(self, time: float) -> FeedbackEvent:
        """The "stop" that ends a learning episode left for a demonstration."""
        stop = Meaning(LEAVE_FOR_DEMO, MeaningKind.CONTROL, control="stop")
        return FeedbackEvent(time, LEAVE_FOR_DEMO, stop, self.teacher.name, extra={"input": "demo"})

    def _demonstrate(self) -> None:
        """Record demonstrations while in ``demo`` mode: one command, one primitive step;
        "stop" keeps the demonstration, "undo" discards it and starts again."""
        # What was said before the click and no step took is not a step of the demonstration.
        self.teacher.hand_over()
        period = (
            self.session.control_period
            if self.session is not None
            else env_control_period(self.env)
        )
        demo = Teleoperation(self.task, self.env, self._demo_rng, self._next_seed(), period)
        self._demo = demo
        try:
            self._drive(demo)
        finally:
            self._demo = None

    def _drive(self, demo: Teleoperation) -> None:
        """One demonstration, driven by the person's commands (see :meth:`_demonstrate`)."""
        self.demo_steps = 0
        self._dirty = True
        self._render(force=True)
        self._publish({"type": "demo", "event": "begin", "count": len(self.demonstrations)})
        self._publish_demo_step(demo.frame, "")
        while self.mode == "demo" and not self._quit.is_set():
            rstate = self.task.predicates.rstate(demo.frame)
            events = self.teacher.poll(
                StepView(-1, demo.steps, demo.time, demo.frame, rstate, None, 0.0)
            )
            if not events:
                self._idle(0.02)
                continue
            for event in events:
                what = demo.take(event)
                self._publish_demo_outcome(event, what, demo)
                if what in ("stop", "undo"):
                    if what == "undo" or not demo.steps:
                        self._publish({"type": "demo", "event": "discarded"})
                    else:
                        self._keep(demo.trace("stopped"))
                    return
                if what is None or event.meaning is None:
                    continue
                self.demo_steps = demo.steps
                self._dirty = True
                self._publish_demo_step(demo.frame, str(event.meaning.command))
                if what == "ended":
                    self._keep(demo.trace("ended"))
                    return
                break  # one step per poll: the next command acts on the new frame

    def _publish_demo_outcome(self, event: FeedbackEvent, what: str | None, demo: Any) -> None:
        """What a queued word became in a demonstration, for the page's timeline (it stayed
        "queued" there): a step, the end that kept or discarded it, or nothing."""
        meaning = event.meaning
        if what in ("step", "ended"):
            outcome = "demonstrated"
        elif what == "stop":
            outcome = "kept" if demo.steps else "discarded"
        elif what == "undo":
            outcome = "discarded"
        else:
            outcome = "ignored"  # a qualifier or an unknown word: no step of a demonstration
        self._publish(
            {
                "type": "applied",
                **event_entry(event),
                "outcome": outcome,
                "command": str(meaning.command) if meaning and meaning.command else "",
                "demo": True,
                "step": demo.steps,
            }
        )

    def _publish_demo_step(self, frame: Any, last: str) -> None:
        rstate = str(self.task.predicates.rstate(frame))
        self.last_step = {
            **self.last_step,
            "rstate": rstate,
            "next_rstate": rstate,  # where the demonstration is: what the state shows
            "rule": "",
            "how": "demonstrated",
            "raction": last,
            "frame": _frame_numbers(frame),
        }
        self._publish(
            {
                "type": "demo",
                "event": "step",
                "steps": self.demo_steps,
                "rstate": rstate,
                "last": last,
                "frame": self.last_step["frame"],
            }
        )

    def _keep(self, trace: Trace) -> None:
        self.demonstrations.append(trace)
        self._publish(
            {
                "type": "demo",
                "event": "kept",
                "count": len(self.demonstrations),
                "steps": len(trace),
                "success": bool(trace.meta.get("success")),
            }
        )

    def save_demonstrations(self, path: Path | None = None) -> Path:
        """Save the demonstrations recorded here as a Minari dataset (worker thread only).

        Raises:
            UserError: none recorded yet, or the directory exists.
        """
        from teachrl.storage.datasets import save_demonstrations

        if not self.demonstrations:
            raise UserError("no demonstrations recorded yet: record one first")
        if path is None:
            from teachrl.storage.sessions import default_store

            store = self.config.store or default_store()
            base = self.config.demos_dir or store.parent / "demos"
            stamp = wallclock.strftime("%Y%m%d-%H%M%S")
            path = base / f"console-{self.session_id or 0}-{stamp}-{len(self.demonstrations)}"
        meta = {
            "demonstrator": "console",
            "seed": self.config.seed,
            "count": len(self.demonstrations),
            "session": self.session_id,
        }
        return save_demonstrations(
            path, self.demonstrations, self.task.name, self.env_name, meta=meta
        )

    def learn_from_demonstrations(self) -> int:
        """Seed the learner with the demonstrations recorded here (worker thread only); return
        the transitions replayed.

        Raises:
            UserError: none recorded yet.
        """
        if not self.demonstrations:
            raise UserError("no demonstrations recorded yet: record one first")
        replayed = self.learner.seed_from_demonstrations(
            tried_episodes(self.demonstrations, self.task, self.config.rq.gamma)
        )
        self._publish({"type": "episode", "point": None, "rules": self.rules()})
        return replayed

    # -- feedback (any thread) -------------------------------------------------------------
    def answer(self, question_id: int, action: str) -> None:
        """Answer the robot's question with the r-action written ``action`` (``move(up)``).

        Raises:
            ValueError: not an action, or not one of those offered.
        """
        self.teacher.answer(question_id, parse_atom(action))

    def give(self, event: FeedbackEvent) -> None:
        """Feedback built elsewhere, for the next step."""
        if self.session is not None:
            self.session.give(event)


def _question_dict(question: Question) -> dict[str, Any]:
    return {
        "id": question.id,
        "options": [str(a) for a in question.options],
        "rstate": question.rstate,
    }


def _frame_numbers(frame: Any) -> dict[str, Any]:
    """The frame's readings as JSON numbers (a scripted teacher reads them from the page);
    what a task caches in its frames (keys starting with ``_``) is left out."""
    out: dict[str, Any] = {}
    for key, value in dict(frame).items():
        if key.startswith("_"):
            continue
        array = np.asarray(value, dtype=float)
        out[key] = [round(float(v), 5) for v in array.ravel()] if array.ndim else float(array)
    return out


def _curve_point(report: EpisodeReport, robot_time: float) -> dict[str, Any]:
    return {
        "episode": report.episode,
        "success": bool(report.success),
        "outcome": report.outcome,
        "reward": round(report.reward, 3),
        "steps": report.steps,
        "episode_time": round(report.robot_time, 3),
        "robot_time": round(robot_time, 3),
        "interventions": report.interventions,
        "stopped": report.stopped,
    }
