"""The teaching loop: one episode of the robot trying the task while a teacher may intervene.

Every interface drives this one loop: the CLI's ``learn`` and ``teach``, the experiments and the
web console. It advances one step at a time (:meth:`TeachingSession.step`) and reports what
happened, so a terminal, a web page and a batch run share the code.

Each step (Algorithm 2 with the paper's section 3.3):

1. poll the teacher; a *command* replaces the agent's r-action (and counts as a demonstration of
   it), a *qualifier* becomes a user reward credited to the steps before it, *stop* ends the
   episode, *undo* cancels the last feedback event;
2. in an r-state never seen, ask the teacher what to do; in every r-state, the generalized
   rules whose preconditions hold become candidates; with nothing known, try a random
   primitive action; either way new r-actions are built;
3. instantiate the r-action into a primitive action (or blend several), step the environment,
   abstract the next frame and apply the Q-learning update with the task reward.
"""

from __future__ import annotations

import dataclasses
import time as wallclock
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np

from teachrl.core.blending import blend_weights
from teachrl.core.demonstrations import command_atom
from teachrl.core.predicates import Frame
from teachrl.core.relational import Atom, RAction, RState, Transition
from teachrl.core.rq import RQLearner
from teachrl.core.shaping import Credit, Shaper, ShapingConfig
from teachrl.core.vocabulary import MeaningKind
from teachrl.errors import TaskLacks
from teachrl.session.primitives import PrimitiveForm
from teachrl.tasks.base import (
    RACTION_STEPS,
    Outcome,
    OutcomeTracker,
    Task,
    env_control_period,
    first_frame,
)
from teachrl.teachers.protocol import FeedbackEvent, FeedbackSource, StepView

ASK_POLICIES = ("unseen", "unruled")
"""Values of :attr:`LoopConfig.ask`."""


@dataclass(frozen=True)
class LoopConfig:
    """How the loop treats unknown states and feedback."""

    ask_when_unknown: bool = True
    """Ask the teacher what to do in an r-state never seen before."""
    ask: str = "unseen"
    """Which unseen r-states the robot asks about, standing still until the answer comes:
    ``unseen`` (the paper: every one) or ``unruled`` (only those where no learned rule whose
    preconditions were seen in training applies; elsewhere the rule is followed at once)."""
    shaping: ShapingConfig = field(default_factory=ShapingConfig)
    """How qualifiers are credited to earlier steps."""
    persistent_feedback: bool = False
    """Off (the paper): a qualifier is a shaping reward "used at that instance", changing the
    Q-values it is credited to. On: it also joins the learner's model of R(s, a), so planning keeps
    it (diluted by later visits): how persistent praise can create a new goal, but also how a
    misrecognized "goal" lingers (``docs/learning.md`` has the figures)."""
    raction_lasts: bool = True
    """An r-action lasts until the r-state changes (it stands for every movement of its kind
    under its preconditions); off, every primitive step is a decision."""
    refuse_inapplicable: bool = True
    """Refuse a command the task says cannot apply in the current r-state ("release" while
    carrying the block, mostly a misheard word): it is counted as ``refused``, not executed."""
    rule_escape: bool = True
    """Where the greedy policy acts on the generalized rule (an r-state it never tried), the
    rule's best r-action is given up for the next one when it brought the robot back to that
    r-state, or left it standing in it: off, it is repeated (a loop until the time limit)."""
    loop_escape: int = 8
    """Where the greedy policy acts on what it learned: after it has come into one r-state this
    many times in an episode (it is going round in a loop), it takes that r-state's next-best
    r-action on the next entry, and so on round its ranking; 0: never."""
    stand_escape: bool = False
    """Where the greedy policy acts on what it learned: when its r-action left the robot
    standing in the r-state, nothing moved (a hand pressing down on the block), it takes the
    next-best r-action there, as :attr:`rule_escape` does for a rule; off, it is repeated."""
    max_raction_steps: int | None = None
    """Longest an r-action lasts, in primitive steps, before the robot decides again; None:
    the task's own (:attr:`~teachrl.tasks.base.Task.raction_steps`, 5 by default)."""
    command_margin: float = 0.0
    """0 (the paper): a command is executed and counted as demonstrated. Above 0 it is also
    the teacher's preference: the commanded r-action's Q-value is raised to this much above
    the best other in that r-state (undoably), so the policy itself follows it."""
    speed: float = 1.0
    """The robot clock: the fraction of the simulator's own speed at which the robot moves.
    Robot time is simulated motion time / ``speed`` plus every second the robot stands still
    for its teacher (:meth:`TeachingSession.add_wait`). Learning on the robot uses
    :data:`~teachrl.teachers.protocol.TEACHING_SPEED` for every condition, with or without a
    teacher, so that all conditions are timed on one clock; practice in the simulator keeps 1."""

    def __post_init__(self) -> None:
        if not 0 < self.speed <= 100:
            raise ValueError("speed must be in (0, 100]")
        if self.ask not in ASK_POLICIES:
            raise ValueError(f"ask must be one of {', '.join(ASK_POLICIES)}, not {self.ask!r}")
        if self.max_raction_steps is not None and self.max_raction_steps < 1:
            raise ValueError("max_raction_steps must be >= 1 (None: the task's own)")
        if self.loop_escape < 0:
            raise ValueError("loop_escape must be >= 0 (0: off)")
        if not 0 <= self.command_margin < float("inf"):
            raise ValueError(
                f"command_margin must be a finite number >= 0, not {self.command_margin}"
            )


LEARNING_LOOP = LoopConfig(ask="unruled", command_margin=5.0)
"""The loop every measured run learns with (``teachrl learn``, ``learn()``, the paper's
experiment, the benchmarks): ask only where no learned rule applies, and a command is the
teacher's preference (the two changes of ``docs/experiments.md``). :class:`LoopConfig`'s own
defaults are the paper's, which the terminal and the console keep (``docs/console.md``)."""


def _stops(event: FeedbackEvent) -> bool:
    """The event is a "stop"."""
    return event.meaning is not None and event.meaning.control == "stop"


def _commands(event: FeedbackEvent) -> bool:
    """The event is a command."""
    return event.meaning is not None and event.meaning.kind is MeaningKind.COMMAND


@dataclass
class StepReport:
    """What happened in one step."""

    episode: int
    step: int
    time: float
    rstate: RState
    raction: RAction | None
    how: str
    """greedy, explore, blend, rule, commanded, asked, random, stopped, or feedback (qualifiers
    taken between steps, no motion: :meth:`TeachingSession.feedback`)."""
    command: np.ndarray | None
    reward_task: float
    reward_user: float
    next_rstate: RState
    done: bool
    success: bool
    events: list[FeedbackEvent] = field(default_factory=list)
    credits: list[Credit] = field(default_factory=list)
    out_of_bounds: bool = False
    refused: list[FeedbackEvent] = field(default_factory=list)
    """Commands among ``events`` that could not apply in ``rstate`` and were not executed."""
    decided: bool = False
    """The r-action was chosen at this step (not an r-step going on from an earlier one, which
    keeps its ``how``)."""

    def with_answer(self, answer: FeedbackEvent | None) -> StepReport:
        """This report with the person's answer to the robot's question among its events, for
        the session record (the loop counts an answer as ``asked``, not as a command): on the
        step that asked, not on the steps the answered r-action goes on for."""
        if answer is None or self.how != "asked" or not self.decided:
            return self
        marked = dataclasses.replace(answer, extra={**answer.extra, "answer": True})
        return dataclasses.replace(self, events=[*self.events, marked])


@dataclass(frozen=True)
class Motion:
    """A step decided and not yet carried out (:meth:`TeachingSession.decide`): the primitive
    the environment is to execute, and what the step's report will say of it."""

    action: Any
    """The environment's action (an array, or an index for a discrete action space)."""
    rstate: RState
    """The r-state it was decided in."""
    origin: RState
    """Where the r-step it belongs to began."""
    raction: RAction
    """The r-action it carries out (the first, when several are blended)."""
    how: str
    """How that r-action was chosen (:attr:`StepReport.how`)."""
    command: np.ndarray
    """The primitive command, as the task instantiated it."""
    events: list[FeedbackEvent]
    credits: list[Credit]
    refused: list[FeedbackEvent]
    user_reward: float
    decided: bool
    """The r-action was chosen at this step."""


@dataclass
class EpisodeReport:
    """What happened in one episode."""

    episode: int
    steps: int
    robot_time: float
    """Seconds on the robot clock: motion at the loop's speed plus waiting."""
    wall_time: float
    reward: float
    """Accumulated reward (task plus user)."""
    task_reward: float
    success: bool
    outcome: str
    """success, incomplete or failed."""
    stopped: bool
    interventions: dict[str, int]
    """Feedback events by kind (command, qualifier, control, unknown) and times asked."""
    new_states: int
    waiting_time: float = 0.0
    """Robot seconds the robot stood still for its teacher (answers, pauses); in ``robot_time``."""
    waits: dict[str, float] = field(default_factory=dict)
    """``waiting_time`` by reason (``answer``: a question in an unseen r-state; ``pause``)."""
    speed: float = 1.0
    """The robot clock's speed in this episode (:attr:`LoopConfig.speed`): ``robot_time`` is
    its motion at this speed; episodes at different speeds are not on one clock."""

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready."""
        return dict(self.__dict__)


@dataclass
class EpisodeState:
    """What :class:`TeachingSession` knows of the episode in progress; a new one each episode."""

    frame: Frame = field(default_factory=dict)
    """The current frame."""
    rstate: RState = field(default_factory=lambda: RState(()))
    """The current r-state."""
    step: int = 0
    """Primitive steps taken."""
    done: bool = False
    """The episode has ended."""
    tracker: OutcomeTracker | None = None
    """Classifies the episode's outcome."""
    counts: Counter[str] = field(default_factory=Counter)
    """Feedback events by kind, and times asked."""
    reward: float = 0.0
    """Reward so far, task plus user."""
    task_reward: float = 0.0
    """Task reward so far."""
    success: bool = False
    """The task is achieved."""
    stopped: bool = False
    """The teacher said stop."""
    new_states: int = 0
    """R-states first met in this episode."""
    start_wall: float = 0.0
    """perf_counter() at the start (for wall time)."""
    pending: list[FeedbackEvent] = field(default_factory=list)
    """Events given, not yet taken."""
    transitions: list[Transition] = field(default_factory=list)
    """The r-steps, for replay."""
    weights: list[float] = field(default_factory=list)
    """Each r-step's replay weight."""
    current: list[tuple[RAction, float]] = field(default_factory=list)
    """The r-step in progress: its (weighted) r-actions."""
    origin: RState = field(default_factory=lambda: RState(()))
    """The r-state the r-step in progress began in."""
    robot_time: float | None = None
    """The env's own motion clock, when it reports one."""
    waits: Counter[str] = field(default_factory=Counter)
    """Seconds stood still for the teacher, by reason."""
    how: str = ""
    """How the r-step in progress was chosen."""
    acc_reward: float = 0.0
    """Discounted reward of the r-step in progress."""
    acc_steps: int = 0
    """Primitive steps of the r-step in progress."""
    last_action: RAction | None = None
    """The r-action of the last step (what the teacher judges)."""
    last_reward: float = 0.0
    """Its task reward."""
    decided: tuple[RState, Frame] | None = None
    """Where the last decision was taken: its r-state and frame."""
    entries: Counter[RState] = field(default_factory=Counter)
    """How many times each r-state was come into (a decision there after one elsewhere)."""
    rule_turns: Counter[RState] = field(default_factory=Counter)
    """Per r-state acted on by the generalized rule: how many of its ranked r-actions were
    given up (:attr:`LoopConfig.rule_escape`)."""
    stands: Counter[RState] = field(default_factory=Counter)
    """Per learned r-state: decisions taken there after one that moved nothing
    (:attr:`LoopConfig.stand_escape`)."""
    not_answers: list[FeedbackEvent] = field(default_factory=list)
    """Commands said while the robot waited for an answer that it could not take there
    (the teacher's ``take_not_answers``): reported as refused with the step that asked."""
    answer: FeedbackEvent | None = None
    """The teacher's answer to the question of this step, as heard (its ``last_answer``), for
    the step's report: the session record keeps it as an event marked ``answer``."""


class TeachingSession:
    """Runs episodes of ``task`` on ``env`` with ``learner``, optionally with a teacher."""

    def __init__(
        self,
        task: Task,
        env: gym.Env[Any, Any],
        learner: RQLearner,
        rng: np.random.Generator,
        teacher: FeedbackSource | None = None,
        config: LoopConfig | None = None,
        control_period: float | None = None,
        on_step: Callable[[StepReport], None] | None = None,
    ) -> None:
        self.task = task
        self.env = env
        self.learner = learner
        self.rng = rng
        self.teacher = teacher
        self.config = config or LoopConfig()
        self.shaper = Shaper(
            self.config.shaping,
            learner.config.alpha,
            learner.model if self.config.persistent_feedback else None,
            learner.feedback_rule,
        )
        self.control_period = control_period or env_control_period(env)
        # A task written to the protocol before it had lasts(): its r-actions last, as
        # BaseTask's do.
        self._lasts: Callable[[RAction], bool] = getattr(task, "lasts", lambda action: True)
        self._task_steps = int(getattr(task, "raction_steps", RACTION_STEPS))
        """The task's longest r-step (a task written before it had ``raction_steps``: 5)."""
        self._primitives = PrimitiveForm(task.name, env.action_space)
        """What a primitive command must be for the environment (an array, an index)."""
        self.on_step = on_step
        """Called with every step's report (session records, live displays)."""
        self.episode = -1
        self.learn = True
        self.greedy = False
        self._ep = EpisodeState(done=True)
        """The episode in progress (or the last one): a new :class:`EpisodeState` each episode."""
        self._candidate_cache: dict[RState, list[RAction]] = {}

    # -- episode control -------------------------------------------------------------------
    @property
    def motion_time(self) -> float:
        """Simulated seconds of motion since the episode began: the env's
        ``info["robot_time"]`` when it reports one (a step may take several control periods),
        else steps x control period."""
        if self._ep.robot_time is not None:
            return self._ep.robot_time
        return self._ep.step * self.control_period

    @property
    def time(self) -> float:
        """Robot time (s) since the episode began, on the robot clock: motion at the loop's
        ``speed`` plus the seconds the robot stood still for its teacher. Teachers, credit
        windows and reports all read this one clock."""
        return self.motion_time / self.config.speed + self.waiting_time

    @property
    def waiting_time(self) -> float:
        """Robot seconds this episode has stood still for the teacher."""
        return float(sum(self._ep.waits.values()))

    def add_wait(self, seconds: float, reason: str) -> None:
        """The robot stood still ``seconds`` for its teacher (an answer, a pause): robot time.

        Raises:
            ValueError: for a negative or non-finite wait.
        """
        if not (seconds >= 0 and seconds < float("inf")):
            raise ValueError(f"a wait must be a finite number of seconds >= 0, not {seconds}")
        self._ep.waits[reason] += float(seconds)

    @property
    def done(self) -> bool:
        """True once the episode has ended."""
        return self._ep.done

    @property
    def rstate(self) -> RState:
        """The current r-state."""
        return self._ep.rstate

    @property
    def frame(self) -> Frame:
        """The current frame."""
        return self._ep.frame

    def begin(self, seed: int | None = None, learn: bool = True, greedy: bool = False) -> None:
        """Start an episode (a random task from ``seed``)."""
        obs, _ = self.env.reset(seed=seed if seed is not None else int(self.rng.integers(2**31)))
        self.begin_from(obs, learn=learn, greedy=greedy)

    def begin_from(self, obs: Any, learn: bool = True, greedy: bool = False) -> None:
        """Start an episode from an observation the caller's own reset returned (an env this
        session does not step: :class:`~teachrl.session.controller.Controller`)."""
        self.episode += 1
        self.learn, self.greedy = learn, greedy
        frame = first_frame(self.task, obs)
        tracker = self.task.outcome_tracker()
        tracker.observe(frame)
        self._ep = EpisodeState(
            frame=frame,
            rstate=self.task.predicates.rstate(frame),
            tracker=tracker,
            start_wall=wallclock.perf_counter(),
        )
        self.shaper.new_episode()

    def view(self, raction: RAction | None = None, reward: float = 0.0) -> StepView:
        """What the teacher sees now."""
        return StepView(
            self.episode,
            self._ep.step,
            self.time,
            self._ep.frame,
            self._ep.rstate,
            raction,
            reward,
        )

    def give(self, event: FeedbackEvent) -> None:
        """Hand feedback to the session from outside the teacher (e.g. a web request)."""
        self._ep.pending.append(event)

    @property
    def has_pending(self) -> bool:
        """Feedback (a command, a control word) waits for the next :meth:`step`."""
        return bool(self._ep.pending)

    def feedback(self) -> StepReport | None:
        """Take the teacher's qualifiers now, without waiting for the next step.

        A qualifier judges what the robot already did and needs no motion, so a live interface
        credits it at once rather than a primitive later. Commands and control words are kept
        for the next :meth:`step`, which acts on them. Touching only the shaper, the counters
        and the rewards, it may be called between steps or while a step is in progress (from
        an observer of the environment's control steps). Returns what was taken as a report
        with ``how == "feedback"`` and no motion, or None when there was nothing to take.
        """
        if self._ep.done or self.teacher is None:
            return None
        polled = self.teacher.poll(self.view(self._ep.last_action, self._ep.last_reward))
        now = [e for e in polled if e.meaning is None or e.meaning.kind is MeaningKind.QUALIFIER]
        self._ep.pending.extend(e for e in polled if not any(e is n for n in now))
        if not now:
            return None
        credits: list[Credit] = []
        user_reward = 0.0
        for event in now:
            if event.pause > 0:
                self.add_wait(event.pause, "pause")
            self._count(event)
            if event.meaning is not None and self.learn:
                credits.append(self._credit(event))
                user_reward += credits[-1].given
        self._ep.reward += user_reward
        return self._feedback_report(now, credits, user_reward)

    def _count(self, event: FeedbackEvent) -> None:
        """Count a feedback event by its kind (``unknown``: not in the vocabulary)."""
        self._ep.counts[event.meaning.kind.value if event.meaning else "unknown"] += 1

    def _feedback_report(
        self,
        events: list[FeedbackEvent],
        credits: list[Credit] | None = None,
        user_reward: float = 0.0,
        refused: list[FeedbackEvent] | None = None,
    ) -> StepReport:
        """Report (and emit) feedback taken between steps: ``how == "feedback"``, no motion."""
        s = self._ep.rstate
        return self._emit(
            StepReport(
                episode=self.episode,
                step=self._ep.step,
                time=self.time,
                rstate=s,
                raction=None,
                how="feedback",
                command=None,
                reward_task=0.0,
                reward_user=user_reward,
                next_rstate=s,
                done=False,
                success=False,
                events=events,
                credits=credits or [],
                refused=refused or [],
            )
        )

    def settle(self) -> None:
        """Take what the teacher still holds when the session stops mid-episode (Ctrl-C while
        the robot waited for an answer), so the record keeps it: qualifiers are credited as
        :meth:`feedback` does; commands and control words, which nothing will carry out now,
        are reported as refused."""
        if self._ep.done:
            return
        self.feedback()
        held, self._ep.pending = self._ep.pending, []
        if held:
            self._feedback_report(held, refused=list(held))

    def _credit(self, event: FeedbackEvent) -> Credit:
        """A qualifier's reward, credited to the steps before it."""
        assert event.meaning is not None
        return self.shaper.apply(
            self.learner.table, event.time, event.meaning.reward, event.intensity
        )

    # -- one step --------------------------------------------------------------------------
    def step(self) -> StepReport:
        """Advance one step; call :meth:`begin` first and stop when :attr:`done`."""
        motion = self.decide()
        if isinstance(motion, StepReport):
            return motion
        return self.moved(motion, *self.env.step(motion.action))

    def decide(self) -> Motion | StepReport:
        """The first half of :meth:`step`: take the teacher's feedback and decide the primitive
        to carry out, without carrying it out. Returns the :class:`Motion` to execute, then to
        hand to :meth:`moved` with what the environment returned; or, when the episode ends
        here ("stop"), that step's report, already emitted."""
        if self._ep.done:
            raise RuntimeError("the episode is over; call begin() for another")
        s = self._ep.rstate
        events = list(self._ep.pending)
        self._ep.pending = []
        if self.teacher is not None:
            # The teacher sees the r-action the robot just took and its reward, so it can judge it.
            events.extend(self.teacher.poll(self.view(self._ep.last_action, self._ep.last_reward)))
        credits: list[Credit] = []
        refused: list[FeedbackEvent] = []
        commanded: RAction | None = None
        user_reward = 0.0
        for event in events:
            if event.pause > 0:
                self.add_wait(event.pause, "pause")
            meaning = event.meaning
            if meaning is None:
                self._ep.counts["unknown"] += 1
                continue
            self._ep.counts[meaning.kind.value] += 1
            if meaning.kind is MeaningKind.CONTROL:
                if meaning.control == "stop":
                    self._ep.stopped = True
                elif meaning.control == "undo":
                    undone = self.shaper.undo(self.learner.table)
                    if undone is not None:
                        credits.append(undone)
            elif meaning.kind is MeaningKind.QUALIFIER and self.learn:
                credit = self._credit(event)
                credits.append(credit)
                user_reward += credit.given
            elif meaning.kind is MeaningKind.COMMAND and meaning.command is not None:
                if self.config.refuse_inapplicable and not self.task.applicable(meaning.command, s):
                    self._ep.counts["refused"] += 1
                    refused.append(event)
                    continue
                commanded = self._raction(meaning.command, s)
        if self._ep.stopped:
            self._commit(s, terminal=False)
            return self._emit(self._finish_stopped(s, events, credits, user_reward))

        origin = self._ep.origin if self._ep.current else s
        decided = commanded is not None or not self._continues(s)
        if decided:
            self._commit(s, terminal=False)  # an r-step cut short (a command, a limit)
            self._ep.how, self._ep.current, command = self._decide(s, commanded)
            self._ep.decided = (s, self._ep.frame)
            origin = self._ep.origin = s
        else:
            command = self._instantiate(self._ep.current)
        if self._ep.not_answers:  # said while it waited, and no answer: refused, as recorded
            events += self._ep.not_answers
            refused += self._ep.not_answers
            self._ep.counts["refused"] += len(self._ep.not_answers)
            self._ep.not_answers = []
        if any(_stops(e) for e in self._ep.pending):
            # "stop" said while the robot waited for an answer ended the question: the robot
            # stops where it stands, without the step it would have guessed. What else was
            # said then is recorded with it; a command in it is carried out by nobody.
            held, self._ep.pending = self._ep.pending, []
            for event in held:
                self._count(event)
            self._ep.stopped = True
            report = self._finish_stopped(s, events + held, credits, user_reward)
            report.refused = [*refused, *(e for e in held if _commands(e))]
            return self._emit(report)
        acting = self._ep.current[0][0]
        return Motion(
            self._primitives.to_env(command, "instantiate's (or blend's)", acting),
            s,
            origin,
            acting,
            self._ep.how,
            command,
            events,
            credits,
            refused,
            user_reward,
            decided,
        )

    def moved(
        self,
        motion: Motion,
        obs: Any,
        reward: SupportsFloat,
        terminated: bool,
        truncated: bool,
        info: dict[str, Any],
    ) -> StepReport:
        """The second half of :meth:`step`: what the environment returned for ``motion``'s
        action (``env.step``'s five values), learned from and reported."""
        s, origin, acting, command = motion.rstate, motion.origin, motion.raction, motion.command
        user_reward, reward = motion.user_reward, float(reward)
        self._ep.step += 1
        if "robot_time" in info:
            self._ep.robot_time = float(info["robot_time"])
        next_frame = self.task.frame(obs, self.time)
        s2 = self.task.predicates.rstate(next_frame)
        success = bool(info.get("is_success", terminated))
        if self.learn:
            if s2 not in self.learner.table:
                self._ep.new_states += 1
                self.learner.table.add_state(s2)
            for action, _ in self._ep.current:
                self.shaper.record_step(self.time, origin, action)
        self._ep.acc_reward += self.learner.config.gamma**self._ep.acc_steps * float(reward)
        self._ep.acc_steps += 1
        self._ep.done = bool(terminated or truncated)
        blocked = bool(info.get("out_of_bounds", False))
        if self._ep.done or s2 != origin or blocked or not self._persistent():
            self._commit(s2, terminal=bool(terminated))
        if self._ep.tracker is not None:
            self._ep.tracker.observe(next_frame)
        self._ep.frame, self._ep.rstate = next_frame, s2
        self._ep.reward += reward + user_reward
        self._ep.task_reward += reward
        self._ep.success = success
        self._ep.last_action, self._ep.last_reward = acting, float(reward)
        return self._emit(
            StepReport(
                self.episode,
                self._ep.step,
                self.time,
                s,
                acting,
                self._ep.how,
                command,
                float(reward),
                user_reward,
                s2,
                self._ep.done,
                success,
                motion.events,
                motion.credits,
                blocked,
                motion.refused,
                motion.decided,
            )
        )

    def _emit(self, report: StepReport) -> StepReport:
        if self._ep.answer is not None and report.how == "asked" and report.decided:
            report, self._ep.answer = report.with_answer(self._ep.answer), None
        if self.on_step is not None:
            self.on_step(report)
        return report

    def _persistent(self) -> bool:
        """Whether the r-step in progress may go on (moves persist; gripper actions do not)."""
        return (
            self.config.raction_lasts
            and len(self._ep.current) > 0
            and all(self._lasts(a) for a, _ in self._ep.current)
            and self._ep.acc_steps < (self.config.max_raction_steps or self._task_steps)
        )

    def _continues(self, s: RState) -> bool:
        return bool(self._ep.current) and s == self._ep.origin and self._persistent()

    def _instantiate(self, weighted: list[tuple[RAction, float]]) -> np.ndarray:
        if len(weighted) == 1:
            return self.task.instantiate(weighted[0][0].atom, self._ep.frame, self.rng)
        primitives = [self.task.instantiate(a.atom, self._ep.frame, self.rng) for a, _ in weighted]
        return self.task.blend(primitives, [w for _, w in weighted])

    def _commit(self, s2: RState, terminal: bool) -> None:
        """Close the r-step in progress: one r-transition per r-action, learned now."""
        if not self._ep.current or self._ep.acc_steps == 0:
            self._ep.current, self._ep.acc_reward, self._ep.acc_steps = [], 0.0, 0
            return
        if self.learn:
            for action, w in self._ep.current:
                t = Transition(
                    self._ep.origin,
                    action,
                    self._ep.acc_reward,
                    s2,
                    terminal,
                    self._ep.acc_steps,
                )
                self.learner.learn(t, w)
                self._ep.transitions.append(t)
                self._ep.weights.append(w)
        self._ep.current, self._ep.acc_reward, self._ep.acc_steps = [], 0.0, 0

    def _decide(
        self, s: RState, commanded: RAction | None
    ) -> tuple[str, list[tuple[RAction, float]], np.ndarray]:
        """Which r-action(s) to take in ``s`` and the primitive command that does it."""
        table = self.learner.table
        frame = self._ep.frame
        if commanded is not None:
            if self.learn:
                # rQ-learning holds a command by its margin; TAMER and COACH, which have no
                # Q-values to hold, take it as advice (rQ-learning's advice is 0).
                margin = 0.0 if self.learner.human_reward_only else self.config.command_margin
                self.shaper.command(table, s, commanded, margin, self.learner.advice)
            return (
                "commanded",
                [(commanded, 1.0)],
                self.task.instantiate(commanded.atom, frame, self.rng),
            )
        if not table.actions(s) and (
            self.config.ask == "unseen" or not self.learner.knows(s, self._candidates(s))
        ):
            asked = self._ask(s)
            if asked is not None:
                return "asked", [(asked, 1.0)], self.task.instantiate(asked.atom, frame, self.rng)
        if self.learn:  # every applicable r-action not tried here joins, valued by generalization
            for candidate, value in self.learner.suggest(s, self._candidates(s)).items():
                table.add_suggested(s, candidate, value)
        elif not table.experienced(s, {c.atom for c in self._candidates(s)}):
            # Evaluating a new instance, or one where nothing tried can apply (a demonstrator
            # drove into what is ahead): act on what generalizes.
            ranked = self.learner.suggest(s, self._candidates(s))
            if ranked:
                best = _nth_best(ranked, self._rule_turn(s))
                return "rule", [(best, 1.0)], self.task.instantiate(best.atom, frame, self.rng)
        action = self.learner.choose(s, self.rng, self.greedy, self._candidates(s), restrict=True)
        if (
            action is not None
            and not self.learn
            and (self.config.loop_escape or self.config.stand_escape)
        ):
            action = self._loop_turn(s, action)
        if action is not None and self.learn:
            table.add(s, action)  # an exploratory pick may be new here
        if action is None:  # nothing known here, or a deliberate try outside what was shown
            command = self.task.random_primitive(frame, self.rng)
            self._primitives.to_env(command, "random_primitive's command")
            atom = command_atom(self.task, frame, command)
            if atom is not None and not isinstance(atom, Atom):
                raise TaskLacks(
                    f"task {self.task.name}: abstract_action returned {atom!r}; return an Atom, "
                    'e.g. Atom("move", ("left",)), or None for no motion'
                )
            if atom is None:  # a primitive with no motion: nothing to learn from it
                atom = self.task.actions[0].atom
                command = self.task.instantiate(atom, frame, self.rng)
            action = self._raction(atom, s)
            if self.learn:
                table.add(s, action)
            return "random", [(action, 1.0)], command
        applicable = {c.atom for c in self._candidates(s)}
        greedy_best = table.best(s, applicable)
        is_greedy = greedy_best is not None and greedy_best[0] == action
        if self.learner.config.blend and is_greedy:
            weighted = blend_weights(
                {a: v for a, v in table.row(s).items() if a.atom in applicable},
                self.task.blend_group,
                self.learner.config.blend_k,
            )
            if len(weighted) > 1:
                return "blend", weighted, self._instantiate(weighted)
        how = "greedy" if is_greedy else "explore"
        return how, [(action, 1.0)], self.task.instantiate(action.atom, frame, self.rng)

    def _rule_turn(self, s: RState) -> int:
        """Which of the generalized rule's ranked r-actions to take in ``s`` now: the best,
        unless it already failed here in this episode (with :attr:`LoopConfig.rule_escape`):
        the robot came back to ``s`` (a cycle), or stayed in it without moving (stuck, e.g. a
        hand resting on the block); then the next one."""
        turns = self._ep.rule_turns
        if self.config.rule_escape and s in turns:
            last = self._ep.decided
            moving = last is not None and last[0] == s and not _same_frame(last[1], self._ep.frame)
            if not moving:
                turns[s] += 1
        return turns.setdefault(s, 0)

    def _loop_turn(self, s: RState, action: RAction) -> RAction:
        """The greedy ``action`` in ``s``, or, once the robot has come into ``s`` more than
        :attr:`LoopConfig.loop_escape` times this episode, the next r-action of its ranking
        by value (one further down at every further entry); with
        :attr:`LoopConfig.stand_escape`, also one further down each time the last r-action
        left the robot standing in ``s``, nothing moved."""
        last = self._ep.decided
        if last is None or last[0] != s:
            self._ep.entries[s] += 1
        elif self.config.stand_escape and _same_frame(last[1], self._ep.frame):
            self._ep.stands[s] += 1
        beyond = self._ep.entries[s] - self.config.loop_escape if self.config.loop_escape else 0
        beyond = max(beyond, self._ep.stands[s])
        if beyond <= 0:
            return action
        applicable = {c.atom for c in self._candidates(s)}
        row = {a: v for a, v in self.learner.table.row(s).items() if a.atom in applicable}
        return _nth_best(row, beyond) if len(row) > 1 else action

    def _ask(self, s: RState) -> RAction | None:
        if self.teacher is None or not self.config.ask_when_unknown:
            return None
        if self.learner.human_reward_only:  # TAMER and COACH have no such question
            return None
        self._ep.counts["asked"] += 1
        # Only applicable r-actions are offered: a misheard answer ("release" for "left") that the
        # task says cannot apply here is no answer, rather than a dropped block.
        # The robot stands still until the answer comes: a person's real wait, measured, unless
        # the teacher states how long its answer took (a simulated person answers at once).
        asked_at = wallclock.perf_counter()
        atom = self.teacher.ask(self.view(), [a.atom for a in self._candidates(s)])
        given = getattr(self.teacher, "last_answer", None)  # the console keeps its own form
        self._ep.answer = given if atom is not None and isinstance(given, FeedbackEvent) else None
        take = getattr(self.teacher, "take_not_answers", None)
        if take is not None:
            self._ep.not_answers.extend(take())
        latency = getattr(self.teacher, "last_latency", None)
        self.add_wait(
            float(latency) if latency is not None else wallclock.perf_counter() - asked_at,
            "answer",
        )
        if getattr(self.teacher, "holds_while_asking", False):
            self.feedback()  # what the person said while the robot waited judges what it did
        if atom is None:
            return None
        action = self._raction(atom, s)
        if self.learn:
            self.learner.table.add(s, action, shown=True)
        return action

    def _candidates(self, s: RState) -> list[RAction]:
        """The r-actions applicable in ``s``, with their preconditions (cached per r-state)."""
        cached = self._candidate_cache.get(s)
        if cached is None:
            cached = self._candidate_cache[s] = [
                self._raction(a.atom, s)
                for a in self.task.actions
                if self.task.applicable(a.atom, s)
            ]
        return cached

    def _raction(self, atom: Atom, s: RState) -> RAction:
        """The r-action of an action atom in ``s``, with the task's preconditions."""
        return RAction(atom, self.task.preconditions(atom, s))

    def _finish_stopped(
        self, s: RState, events: list[FeedbackEvent], credits: list[Credit], user_reward: float
    ) -> StepReport:
        self._ep.done = True
        self._ep.reward += user_reward
        return StepReport(
            self.episode,
            self._ep.step,
            self.time,
            s,
            None,
            "stopped",
            None,
            0.0,
            user_reward,
            s,
            True,
            False,
            events,
            credits,
        )

    # -- whole episodes --------------------------------------------------------------------
    def report(self) -> EpisodeReport:
        """The report of the current (or just finished) episode."""
        outcome: Outcome = (
            self._ep.tracker.outcome(self._ep.success)
            if self._ep.tracker is not None
            else Outcome(self._ep.success, False, False)
        )
        return EpisodeReport(
            episode=self.episode,
            steps=self._ep.step,
            robot_time=self.time,
            wall_time=wallclock.perf_counter() - self._ep.start_wall,
            reward=self._ep.reward,
            task_reward=self._ep.task_reward,
            success=self._ep.success,
            outcome=outcome.category,
            stopped=self._ep.stopped,
            interventions=dict(self._ep.counts),
            new_states=self._ep.new_states,
            waiting_time=self.waiting_time,
            waits=dict(self._ep.waits),
            speed=self.config.speed,
        )

    def run_episode(
        self,
        seed: int | None = None,
        learn: bool = True,
        greedy: bool = False,
        pace: Callable[[TeachingSession], None] | None = None,
    ) -> EpisodeReport:
        """Run one whole episode and return its report; ``pace`` (e.g. a :class:`WallPacer`)
        is called after every step, so live teaching can hold the robot to the wall clock."""
        self.begin(seed, learn=learn, greedy=greedy)
        while not self._ep.done:
            self.step()
            if pace is not None:
                pace(self)
        if learn:
            self.end_episode()
        return self.report()

    def end_episode(self) -> None:
        """Learning between episodes: replay this one, plan, decay exploration."""
        self.learner.end_episode(self._ep.transitions, self._ep.weights)


class WallPacer:
    """Holds a session's robot clock to the wall clock, for a person watching it live.

    Called after every step, it sleeps until the wall clock has caught up with the robot time
    gone by since the episode began (motion at the loop's speed, and waits). After falling
    behind by more than ``slack`` seconds (a slow step, a blocked thread) it starts over from
    now rather than rushing to catch up. :meth:`delay` gives the wait without sleeping, for a
    caller that has other work to do meanwhile (the web console renders frames).
    """

    def __init__(self, slack: float = 0.5) -> None:
        self.slack = slack
        self._episode: int | None = None
        self._base_wall = 0.0
        self._base_time = 0.0

    def rebase(self, session: TeachingSession) -> None:
        """Count from now (a new episode, a pause, a speed change)."""
        self._episode = session.episode
        self._base_wall, self._base_time = wallclock.monotonic(), session.time

    def delay(self, session: TeachingSession) -> float:
        """Wall seconds until the wall clock reaches the session's robot time (0: go on)."""
        if self._episode != session.episode:
            self.rebase(session)
        target = self._base_wall + (session.time - self._base_time)
        now = wallclock.monotonic()
        if now > target + self.slack:
            self._base_wall, self._base_time = now, session.time
            return 0.0
        return max(0.0, target - now)

    def __call__(self, session: TeachingSession) -> None:
        wait = self.delay(session)
        if wait > 0:
            wallclock.sleep(wait)


def _nth_best(values: dict[RAction, float], n: int) -> RAction:
    """The ``n``-th r-action by value (0: the best), round the ranking when ``n`` passes its
    end: what an escape takes once the better ones got the robot nowhere."""
    ranked = sorted(values, key=lambda a: -values[a])
    return ranked[n % len(ranked)]


def _same_frame(a: Frame, b: Frame) -> bool:
    """Two frames with the same readings: nothing moved in between (the clock, ``time``, and
    what a task caches under ``_`` keys aside)."""

    def readings(f: Frame) -> list[Any]:
        return [k for k in f if k != "time" and not str(k).startswith("_")]

    keys = readings(a)
    if keys != readings(b):
        return False
    return all(np.allclose(np.asarray(a[k]), np.asarray(b[k]), atol=1e-6) for k in keys)
