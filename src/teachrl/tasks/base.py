"""What a task provides: predicates, r-actions, task reward, expert, outcome and environments.

A task is everything specific to one problem; the core, the session and the interfaces only see
this protocol. Tasks are found by name in :data:`teachrl.tasks.TASKS`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import gymnasium as gym
import numpy as np

from teachrl.core.blending import combine
from teachrl.core.demonstrations import Trace, TrackedMotion
from teachrl.core.predicates import Frame, PredicateSet, TaskDefinitionError, task_code_failed
from teachrl.core.relational import Atom, RAction, RState
from teachrl.errors import NoDemonstrator, TaskLacks, UserError

STORE_FRAMES = (
    "set observation_size and action_size and define encode_frame(frame) -> a vector and "
    "decode_frame(vector, time) -> a frame"
)
"""What a task defines so that its demonstrations can be saved (``storage.datasets``)."""

RACTION_STEPS = 5
"""A task's :attr:`Task.raction_steps` unless it says otherwise."""


@dataclass
class Outcome:
    """How an episode ended, in the paper's three categories (section 4)."""

    success: bool
    reached_start: bool
    reached_target: bool

    @property
    def category(self) -> str:
        """``success``, ``incomplete`` (reached both positions, not delivered) or ``failed``."""
        if self.success:
            return "success"
        if self.reached_start and self.reached_target:
            return "incomplete"
        return "failed"


@dataclass(frozen=True)
class Benchmark:
    """The standard environment a robot environment wraps: what off-the-shelf RL trains on.

    ``teachrl experiment peers`` trains library baselines (TQC, SAC with hindsight replay) on it,
    with the RL Zoo's hyper-parameters for ``zoo_id``; its reset seeds pose the same tasks as the
    robot environment's.
    """

    env_id: str
    """The gymnasium id (``FetchPickAndPlace-v4``)."""
    zoo_id: str
    """The name the RL Zoo's hyper-parameter files give it (``FetchPickAndPlace-v1``)."""
    make: Callable[..., gym.Env[Any, Any]]
    """Builds it (goal-conditioned dictionary observations, the env's own actions and limit)."""


class LiveView(Protocol):
    """Pictures of a running environment for a live view (the web console), rendered off the
    teaching loop's thread so that drawing never slows the robot or delays its feedback.

    The loop's thread calls :meth:`capture` (cheap: a copy of what a picture needs); a render
    thread of the viewer's own calls :meth:`render` on those copies and, at the end,
    :meth:`close`. A view whose environment moves within one step (Fetch: a primitive lasts
    several control steps of many physics sub-steps) calls the callback given to
    :meth:`on_motion` with a fresh capture each time it moved, so the view shows the motion and
    not only where each step ends.
    """

    def capture(self, frame: Frame) -> Any:
        """A copy of the state ``frame`` stands for, for :meth:`render` (loop's thread)."""
        ...

    def render(self, state: Any) -> np.ndarray:
        """An RGB ``uint8`` picture (height x width x 3) of a captured state (render thread)."""
        ...

    def on_motion(self, callback: Callable[[Any], None] | None) -> None:
        """Have ``callback(capture)`` called whenever the environment moved within a step."""
        ...

    def close(self) -> None:
        """Free what :meth:`render` holds (render thread)."""
        ...


class DrawnView:
    """The live view of an environment with no pixels of its own: the task's drawing of each
    frame (``draw``, what its videos show)."""

    def __init__(self, draw: Callable[[Frame], np.ndarray]) -> None:
        self.draw = draw

    def capture(self, frame: Frame) -> Frame:
        """The frame, its arrays copied (an environment may reuse its buffers)."""
        return {k: np.array(v) if isinstance(v, np.ndarray) else v for k, v in frame.items()}

    def render(self, state: Frame) -> np.ndarray:
        return self.draw(state)

    def on_motion(self, callback: Callable[[Any], None] | None) -> None:
        """A drawn environment is seen only between steps."""

    def close(self) -> None:
        """Nothing to free."""


class OutcomeTracker(Protocol):
    """Watches the frames of one episode to classify its outcome."""

    def observe(self, frame: Frame) -> None:
        """Record one frame."""

    def outcome(self, success: bool) -> Outcome:
        """The outcome once the episode is over."""
        ...


class Task(Protocol):
    """A teachable task."""

    name: str
    predicates: PredicateSet
    actions: tuple[RAction, ...]
    """The r-actions a teacher may command."""
    envs: Mapping[str, Callable[..., gym.Env[Any, Any]]]
    """Environment factories by name (``kinematic``, ``fetch``); the first is the cheap one."""
    default_env: str
    """The environment ``learn``, ``evaluate`` and ``teach`` use unless told otherwise."""
    robot: str
    """The environment that stands for the real robot (the paper's experiment runs on it)."""
    simulator: str
    """The cheap environment: scripted demonstrations and interleaved practice run on it."""
    vocabulary: Path | None
    """The task's vocabulary file (None: the shipped one, the paper's Table 1, less the
    commands of r-actions the task does not have)."""
    outcomes: str
    """What success, incomplete and failed mean on this task, for reports (one sentence)."""
    paper_figures: bool
    """Whether the paper's published figures (its Table 2, test and speed-up) are of this task,
    so that a report may set them beside ours."""
    raction_steps: int
    """Longest a lasting r-action goes on, in primitive steps, before the robot decides again
    (:data:`RACTION_STEPS` by default: pick-and-place's moves of up to 5 cm a step cross a band
    of its predicates in a few). A task whose primitive is one step of a slow system (a physics
    step of MountainCar) wants more, or an environment that repeats its action."""
    practice_first: float
    """Seconds of simulated robot time the robot practises in ``simulator`` after its
    demonstrations and before its first real episode, in the conditions with simulation (0:
    none). Worth it where practice without a teacher improves the demonstrated policy."""
    replayable: tuple[str, ...]
    """The environments in which scoring a run's policy snapshots replays what an earlier
    snapshot already simulated (:mod:`teachrl.session.replay`). Each must be a function of the
    reset seed and the actions sent (no randomness of its own after a seeded reset, nothing
    carried from one episode to the next), and slow enough to be worth it: a physics
    simulator, not a cheap kinematic one. () for none, the default: declare only what a test
    has shown."""

    def frame(self, observation: Any, time: float) -> Frame:
        """The frame of an environment observation."""
        ...

    def abstract_action(self, frame: Frame, command: np.ndarray) -> Atom | None:
        """The action atom of a primitive command (None: no motion)."""
        ...

    def instantiate(self, atom: Atom, frame: Frame, rng: np.random.Generator) -> np.ndarray:
        """A primitive command for an r-action, drawn among those it stands for."""
        ...

    def random_primitive(self, frame: Frame, rng: np.random.Generator) -> np.ndarray:
        """A random primitive command."""
        ...

    def task_reward(self, frame: Frame, next_frame: Frame) -> tuple[float, bool]:
        """R_task of a step and whether the goal was reached."""
        ...

    def preconditions(self, atom: Atom, state: RState) -> RState:
        """The atoms of ``state`` an action depends on: its r-action's preconditions."""
        ...

    def applicable(self, atom: Atom, state: RState) -> bool:
        """Whether the action ``atom`` can apply in ``state`` (a candidate for the learner)."""
        ...

    def expert(self, frame: Frame) -> Atom:
        """The right r-action in a frame."""
        ...

    def acceptable(self, frame: Frame) -> frozenset[Atom]:
        """The r-actions a person who knows the task would call right in a frame (the simulated
        teacher praises these and blames the others); the expert's always among them."""
        ...

    def blend_group(self, action: RAction) -> str | None:
        """The direction group of an r-action for blending, or None."""
        ...

    def lasts(self, action: RAction) -> bool:
        """Whether the r-action goes on until the r-state changes (a motion: every movement of
        its kind, SMDP-style) rather than for one primitive step (a grasp, a release)."""
        ...

    def outcome_tracker(self) -> OutcomeTracker:
        """A fresh tracker for one episode."""
        ...

    def describe(self, frame: Frame) -> str:
        """A compact text view of a frame (for the terminal)."""
        ...

    def blend(self, primitives: Sequence[np.ndarray], weights: Sequence[float]) -> np.ndarray:
        """The primitive command of several weighted r-actions taken at once (blending)."""
        ...

    def demonstrate(
        self, env: gym.Env[Any, Any], count: int, rng: np.random.Generator
    ) -> list[Trace]:
        """``count`` demonstrations on ``env`` by the task's scripted (non-expert) demonstrator."""
        ...

    def draw(self, frame: Frame) -> np.ndarray:
        """A picture (RGB ``uint8``, height x width x 3) of a frame, for videos."""
        ...

    def video_options(self, env: str) -> dict[str, Any]:
        """Environment options that make ``env`` render pixels for a video ({} to draw frames)."""
        ...

    def live_view(self, env: gym.Env[Any, Any], height: int) -> LiveView:
        """The live view of ``env`` (made with :meth:`video_options`), pictures about
        ``height`` pixels high (a drawing may keep its own size)."""
        ...

    def encode_frame(self, frame: Frame) -> np.ndarray:
        """A frame as a fixed-size vector, for storing demonstrations."""
        ...

    def decode_frame(self, observation: np.ndarray, time: float) -> Frame:
        """Inverse of :meth:`encode_frame` (ground truth a vector cannot hold may be absent)."""
        ...

    observation_size: int
    """Numbers per encoded frame."""
    action_size: int
    """Numbers per primitive command."""

    mocap_points: tuple[str, ...]
    """The points a motion-capture CSV tracks for this task (three columns each); () for none."""
    mocap_flags: tuple[str, ...]
    """The optional 0/1 columns of its motion-capture CSV."""

    def from_mocap(self, motion: TrackedMotion) -> Trace:
        """A demonstration from a person's tracked motion (:attr:`mocap_points`)."""
        ...


class SuccessTracker:
    """The simplest outcome tracker: success or failed (no "incomplete")."""

    def observe(self, frame: Frame) -> None:
        """Nothing to watch."""

    def outcome(self, success: bool) -> Outcome:
        """Success, else failed."""
        return Outcome(success, success, success)


class BaseTask:
    """Defaults for a new task, so defining one takes its predicates and a few methods.

    A subclass sets ``name``, ``predicates``, ``actions`` and ``envs`` and implements
    :meth:`frame`, :meth:`abstract_action`, :meth:`instantiate` and :meth:`task_reward`; the rest
    has sensible defaults: every r-action applies everywhere and depends on the whole r-state, a
    random primitive is a random r-action instantiated, nothing blends, and an episode either
    succeeds or fails. See ``examples/corridor_task.py`` for a complete task.
    """

    name = "task"
    predicates: PredicateSet
    actions: tuple[RAction, ...] = ()
    envs: Mapping[str, Callable[..., gym.Env[Any, Any]]] = {}
    vocabulary: Path | None = None
    observation_size = 0
    action_size = 0
    benchmarks: Mapping[str, Benchmark] = {}
    """The standard environment behind each robot environment, where there is one."""
    outcomes = (
        "Success: the task's own test of success at the end of an episode; failed: any other "
        "ending (the default tracker has no incomplete episodes)."
    )
    paper_figures = False
    practice_first = 0.0
    replayable: tuple[str, ...] = ()
    raction_steps = RACTION_STEPS

    @property
    def default_env(self) -> str:
        """By default the first environment."""
        return self._envs()[0]

    @property
    def simulator(self) -> str:
        """By default the first environment is the cheap one."""
        return self._envs()[0]

    @property
    def robot(self) -> str:
        """By default the last environment is the robot."""
        return self._envs()[-1]

    def _envs(self) -> list[str]:
        if not self.envs:
            raise TaskLacks(
                f"task {self.name} has no environment: give its class envs = "
                '{"sim": YourGymnasiumEnv} (any factory of a Gymnasium env)'
            )
        return list(self.envs)

    def frame(self, observation: Any, time: float) -> Frame:
        """The frame of an observation: by default the observation is already a mapping."""
        try:
            return dict(observation)
        except (TypeError, ValueError):
            raise TaskLacks(
                f"task {self.name}: its environment's observation, of type "
                f"{type(observation).__name__}, is no mapping; define frame(observation, time) "
                "returning a dict of what its predicates read"
            ) from None

    def abstract_action(self, frame: Frame, command: np.ndarray) -> Atom | None:
        raise self._lacks("abstract_action(frame, command) -> the Atom of a primitive command")

    def instantiate(self, atom: Atom, frame: Frame, rng: np.random.Generator) -> np.ndarray:
        raise self._lacks("instantiate(atom, frame, rng) -> a primitive command for an r-action")

    def task_reward(self, frame: Frame, next_frame: Frame) -> tuple[float, bool]:
        raise self._lacks("task_reward(frame, next_frame) -> (reward, done) of a step")

    def _lacks(self, method: str) -> TaskLacks:
        return TaskLacks(
            f"task {self.name} has no {method}; define it (examples/corridor_task.py has one)"
        )

    def random_primitive(self, frame: Frame, rng: np.random.Generator) -> np.ndarray:
        """A random applicable r-action, instantiated."""
        state = self.predicates.rstate(frame)
        choices = [a for a in self.actions if self.applicable(a.atom, state)] or list(self.actions)
        return self.instantiate(choices[int(rng.integers(len(choices)))].atom, frame, rng)

    def preconditions(self, atom: Atom, state: RState) -> RState:
        """By default an r-action depends on the whole r-state it was built in."""
        return state

    def applicable(self, atom: Atom, state: RState) -> bool:
        """By default every r-action applies everywhere."""
        return True

    def expert(self, frame: Frame) -> Atom:
        """The right action (only needed by the scripted demonstrator and simulated teacher)."""
        raise TaskLacks(
            f"task {self.name} has no expert: the simulated teacher and the scripted "
            "demonstrator need expert(frame) -> Atom; define it, teach it yourself (teachrl "
            "teach), or choose conditions without a simulated teacher (rl; hd-rl or hd-s-rl "
            "with demonstrations: learn --demos-from DIR, or a demonstrate() of its own)"
        )

    def acceptable(self, frame: Frame) -> frozenset[Atom]:
        """By default only the expert's r-action is right."""
        return frozenset((self.expert(frame),))

    def blend_group(self, action: RAction) -> str | None:
        """By default nothing blends."""
        return None

    def lasts(self, action: RAction) -> bool:
        """By default every r-action lasts until the r-state changes (at most
        :attr:`raction_steps` steps)."""
        return True

    def outcome_tracker(self) -> OutcomeTracker:
        """Success or failed."""
        return SuccessTracker()

    def describe(self, frame: Frame) -> str:
        """The frame's readings, one line (numbers to 3 decimals, in arrays too: ``x=9.703``,
        ``pos=[3.679 6.619]``, not ``x=9.703206539154053``)."""

        def text(value: Any) -> str:
            if isinstance(value, float | np.floating):
                return f"{value:.3f}"
            if isinstance(value, np.ndarray) and np.issubdtype(value.dtype, np.floating):
                return np.array2string(value, precision=3, suppress_small=True)
            return str(value)

        return ", ".join(f"{k}={text(v)}" for k, v in frame.items())

    def blend(self, primitives: Sequence[np.ndarray], weights: Sequence[float]) -> np.ndarray:
        """The weighted sum of the commands, clipped to [-1, 1]."""
        return np.clip(combine(primitives, weights), -1.0, 1.0)

    def demonstrate(
        self, env: gym.Env[Any, Any], count: int, rng: np.random.Generator
    ) -> list[Trace]:
        """A task without a scripted demonstrator is taught by people only."""
        raise NoDemonstrator(
            f"task {self.name} has no scripted demonstrator: define demonstrate(env, count, rng), "
            "give learn --demos-from DIR (recorded with teachrl demos record) or --demos 0, or "
            "choose conditions without demonstrations (rl; rl-fb for a task with an expert)"
        )

    def draw(self, frame: Frame) -> np.ndarray:
        """A task without a renderer cannot make videos."""
        raise TaskLacks(
            f"task {self.name} cannot draw its frames: define draw(frame) -> an RGB image "
            "to record videos"
        )

    def video_options(self, env: str) -> dict[str, Any]:
        """By default frames are drawn."""
        return {}

    def live_view(self, env: gym.Env[Any, Any], height: int) -> LiveView:
        """By default the live view draws the frames (:meth:`draw`)."""
        return DrawnView(self.draw)

    def encode_frame(self, frame: Frame) -> np.ndarray:
        raise TaskLacks(f"task {self.name} cannot store its frames: {STORE_FRAMES}")

    def decode_frame(self, observation: np.ndarray, time: float) -> Frame:
        raise TaskLacks(f"task {self.name} cannot store its frames: {STORE_FRAMES}")

    mocap_points: tuple[str, ...] = ()
    mocap_flags: tuple[str, ...] = ()

    def from_mocap(self, motion: TrackedMotion) -> Trace:
        """A task without ``mocap_points`` is not demonstrated by motion capture."""
        raise TaskLacks(
            f"task {self.name} has no motion-capture format: define mocap_points and "
            "from_mocap(motion)"
        )


class RulesTask(BaseTask):
    """A task whose action rules live in one module, ``rules``: its ``abstract_action``,
    ``instantiate``, ``task_reward``, ``preconditions`` and ``applicable`` functions are the
    task's methods (both built-in tasks keep their predicates and rules in ``predicates.py``)."""

    rules: Any = None
    """The module (or object) with the five functions."""

    def abstract_action(self, frame: Frame, command: np.ndarray) -> Atom | None:
        result: Atom | None = self.rules.abstract_action(frame, command)
        return result

    def instantiate(self, atom: Atom, frame: Frame, rng: np.random.Generator) -> np.ndarray:
        result: np.ndarray = self.rules.instantiate(atom, frame, rng)
        return result

    def task_reward(self, frame: Frame, next_frame: Frame) -> tuple[float, bool]:
        result: tuple[float, bool] = self.rules.task_reward(frame, next_frame)
        return result

    def preconditions(self, atom: Atom, state: RState) -> RState:
        result: RState = self.rules.preconditions(atom, state)
        return result

    def applicable(self, atom: Atom, state: RState) -> bool:
        return bool(self.rules.applicable(atom, state))


def first_frame(task: Task, observation: Any) -> Frame:
    """``task.frame`` of an episode's first observation, checked once an episode: a mapping of
    named readings, which every predicate reads (a user's ``frame`` that returns anything else
    is named in one line, not met as a TypeError inside a predicate)."""
    frame = task.frame(observation, 0.0)
    if not isinstance(frame, Mapping):
        raise TaskDefinitionError(
            f"task {task.name}: frame(observation, time) returned {type(frame).__name__}; "
            'return a dict of named readings, e.g. {"x": 0.4, "time": time}'
        )
    return frame


def scripted_demonstrations(
    task: Task, env: gym.Env[Any, Any], count: int, rng: np.random.Generator
) -> list[Trace]:
    """``task.demonstrate``'s traces, checked: a list of :class:`Trace` (one line naming the
    method when a user's task returns anything else, not a traceback where they are read)."""
    try:
        traces = task.demonstrate(env, count, rng)
    except (UserError, TaskDefinitionError):
        raise
    except Exception as error:  # a user's demonstrator's own bug (or its env's, stepped by it)
        raise task_code_failed(f"task {task.name}'s demonstrate", error) from error
    if not isinstance(traces, list | tuple) or not all(isinstance(t, Trace) for t in traces):
        raise UserError(  # not TaskLacks: the task has a demonstrator, a wrong one
            f"task {task.name}: demonstrate returned {type(traces).__name__}; return a list of "
            "Trace, one per demonstration"
        )
    return list(traces)


def env_control_period(env: gym.Env[Any, Any]) -> float:
    """Seconds of robot time per step: the env's ``control_period`` or ``dt``, else 1/fps
    (the loop's, and its demonstrations' by keys, when the env reports no time of its own)."""
    base = env.unwrapped
    for name in ("control_period", "dt"):
        value = getattr(base, name, None)
        if isinstance(value, (int, float)) and value > 0:
            return float(value)
    fps = env.metadata.get("render_fps") or 25
    return 1.0 / float(fps)
