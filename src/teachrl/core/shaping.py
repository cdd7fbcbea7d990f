"""Dynamic reward shaping: R = R_task + R_user, with the user's reward credited late (section 3.3).

People judge what they saw a moment ago, so a qualifier given at time t is credited to the steps
whose time lies in ``[t - max_delay, t - min_delay]``, weighted by a reaction-time kernel (a gamma
density peaking around ``peak`` seconds, as in TAMER's credit assignment), the weights summing to
one. Each credited step gets an extra update ``Q(s, a) += alpha * w * R_user``: the task part of
the reward was applied when the step happened, the user part arrives now. Every such change is
recorded, so "undo" can take the last event's effect off the table exactly.

>>> weights = credit_weights(2.0, [0.0, 1.0, 1.5, 1.9], ShapingConfig())
>>> [i for i, _ in weights]
[0, 1, 2]
>>> round(sum(w for _, w in weights), 6)
1.0
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

from teachrl.core.model import RelationalModel
from teachrl.core.qtable import QTable
from teachrl.core.relational import RAction, RState


@dataclass(frozen=True)
class ShapingConfig:
    """How a qualifier's reward is spread over the steps before it, in seconds of the person's
    time, which is the robot clock's (:attr:`teachrl.session.loop.LoopConfig.speed`)."""

    min_delay: float = 0.2
    """Seconds: steps more recent than this are too recent to have been judged."""
    max_delay: float = 4.0
    """Seconds: steps older than this are not credited."""
    peak: float = 0.8
    """Seconds: the most likely reaction time (mode of the gamma kernel)."""
    shape: float = 2.0
    """Shape of the gamma kernel (2 gives a skewed bump; larger is narrower)."""
    intensity_bounds: tuple[float, float] = (0.5, 2.0)
    """Loud or urgent feedback scales its reward by its intensity, clamped to these bounds."""

    def __post_init__(self) -> None:
        if not 0 <= self.min_delay < self.max_delay:
            raise ValueError("need 0 <= min_delay < max_delay")
        if self.peak <= 0 or self.shape < 1:
            raise ValueError("need peak > 0 and shape >= 1")
        lo, hi = self.intensity_bounds
        if not 0 < lo <= 1 <= hi:
            raise ValueError("intensity_bounds must satisfy 0 < low <= 1 <= high")


def _kernel(delay: float, config: ShapingConfig) -> float:
    scale = config.peak / (config.shape - 1) if config.shape > 1 else config.peak
    return float(delay ** (config.shape - 1) * math.exp(-delay / scale))


def credit_weights(
    event_time: float, step_times: Sequence[float], config: ShapingConfig
) -> list[tuple[int, float]]:
    """The steps a qualifier given at ``event_time`` is credited to, and their weights (sum 1).

    When no step lies in the window (feedback very early or very late), the most recent step
    before ``event_time - min_delay`` gets it all, or the last step if there is none.
    """
    raw = []
    for i, t in enumerate(step_times):
        delay = event_time - t
        if config.min_delay <= delay <= config.max_delay:
            raw.append((i, _kernel(delay, config)))
    total = sum(w for _, w in raw)
    if raw and total > 0:
        return [(i, w / total) for i, w in raw]
    if not step_times:
        return []
    older = [i for i, t in enumerate(step_times) if event_time - t >= config.min_delay]
    return [(older[-1] if older else len(step_times) - 1, 1.0)]


def scaled_reward(reward: float, intensity: float, config: ShapingConfig) -> float:
    """A qualifier's reward scaled by how strongly it was said, within the configured bounds."""
    lo, hi = config.intensity_bounds
    return reward * min(hi, max(lo, intensity))


Change = tuple[RState, RAction, float]
"""(r-state, r-action, amount added to its value)."""

FeedbackRule = Callable[[QTable, RState, RAction, float, float, float], list[Change]]
"""How a credited step's share of a user reward changes the table: called with the table, the
step's r-state and r-action, its credit weight, the reward and the step size; returns what to
add to which cells (the learner's, :attr:`teachrl.core.rq.RQLearner.feedback_rule`)."""


def additive_rule(
    table: QTable, state: RState, action: RAction, weight: float, reward: float, step: float
) -> list[Change]:
    """Dynamic reward shaping's update: ``Q(s, a) += step * weight * R_user``."""
    return [(state, action, step * weight * reward)]


@dataclass
class StepRecord:
    """A step the user may judge: when it happened and which Q cell it touched."""

    time: float
    rstate: RState
    raction: RAction


@dataclass
class Credit:
    """The effect of one feedback event on the table, kept so it can be undone."""

    event_id: int
    reward: float
    changes: list[tuple[RState, RAction, float, float]] = field(default_factory=list)
    """(r-state, r-action, delta added to Q, share of the user reward credited)."""
    times: list[float] = field(default_factory=list)
    """Robot time of each credited step, parallel to ``changes`` (for session records)."""
    shown: list[tuple[RState, RAction]] = field(default_factory=list)
    """Cells a command counted as demonstrated (undo takes the demonstration back)."""

    @property
    def given(self) -> float:
        """The user reward the qualifier gave: its reward when it reached a step, none when
        nothing was there to credit (said before an episode's first step)."""
        return self.reward if self.changes else 0.0


class Shaper:
    """Applies user rewards to a Q-table with delayed credit, and undoes them on request."""

    def __init__(
        self,
        config: ShapingConfig | None = None,
        alpha: float = 0.3,
        model: RelationalModel | None = None,
        rule: FeedbackRule = additive_rule,
    ) -> None:
        self.config = config or ShapingConfig()
        self.alpha = alpha
        self.model = model
        """When the learner plans, user rewards also enter the model's R(s, a), so planning
        keeps them (R = R_task + R_user) instead of washing them out."""
        self.rule = rule
        """What a credited share does to the table (shaping's addition; TAMER's, COACH's)."""
        self.steps: list[StepRecord] = []
        self.history: list[Credit] = []
        self._next_id = 0

    def record_step(self, time: float, rstate: RState, raction: RAction) -> None:
        """Remember a step so later feedback can be credited to it."""
        self.steps.append(StepRecord(time, rstate, raction))
        # Only steps inside the window can ever be credited again; keep the list short.
        horizon = time - self.config.max_delay - 1.0
        if len(self.steps) > 256 and self.steps[0].time < horizon:
            self.steps = [s for s in self.steps if s.time >= horizon]

    def new_episode(self) -> None:
        """Forget the steps of the last episode (feedback does not reach across episodes)."""
        self.steps.clear()

    def apply(
        self, table: QTable, event_time: float, reward: float, intensity: float = 1.0
    ) -> Credit:
        """Credit a qualifier's reward to the steps before ``event_time``; return what changed."""
        r = scaled_reward(reward, intensity, self.config)
        credit = Credit(self._next_id, r)
        self._next_id += 1
        times = [s.time for s in self.steps]
        for index, weight in credit_weights(event_time, times, self.config):
            step = self.steps[index]
            for rstate, raction, delta in self.rule(
                table, step.rstate, step.raction, weight, r, self.alpha
            ):
                # The share is the credited step's; COACH's changes to the other r-actions of
                # its r-state carry none.
                own = rstate == step.rstate and raction == step.raction
                share = weight * r if own else 0.0
                table.set(rstate, raction, table.q(rstate, raction) + delta)
                if self.model is not None and own:
                    self.model.add_user_reward(rstate, raction, share)
                credit.changes.append((rstate, raction, delta, share))
                credit.times.append(step.time)
        self.history.append(credit)
        return credit

    def command(
        self,
        table: QTable,
        state: RState,
        action: RAction,
        margin: float = 0.0,
        advice: float = 0.0,
    ) -> Credit:
        """Count a command as a demonstration of ``action`` in ``state``, undoably.

        The motion itself cannot be undone (the robot moved), and what it led to is experience
        like any other; "undo" takes back that the person *showed* it. With ``margin`` > 0 the
        command is also taken as the person's preference: ``action``'s Q-value is raised to
        ``margin`` above the best other r-action's in ``state`` (a large-margin step, as
        learning from demonstrations with a margin does), so the greedy policy follows it until
        experience says otherwise. With ``advice`` != 0 the command is also a judgement of
        ``action`` in ``state``: the learner's rule credits it that reward in full, as if the
        person had said it of the step (TAMER's and COACH's action advice).

        >>> from teachrl.core.relational import Atom, RAction, RState
        >>> table, s = QTable(), RState.of([Atom("far")])
        >>> up, down = RAction.parse("move(up)"), RAction.parse("move(down)")
        >>> table.set(s, down, 5.0)
        >>> shaper = Shaper()
        >>> _ = shaper.command(table, s, up, margin=2.0)
        >>> table.q(s, up)
        7.0
        >>> _ = shaper.undo(table); table.q(s, up)
        0.0
        """
        table.add(state, action, shown=True)
        credit = Credit(self._next_id, 0.0, shown=[(state, action)])
        if margin > 0:
            others = [v for a, v in table.row(state).items() if a != action]
            target = max(others, default=table.q(state, action)) + margin
            delta = max(0.0, target - table.q(state, action))
            if delta > 0:
                table.set(state, action, table.q(state, action) + delta)
                credit.changes.append((state, action, delta, 0.0))
        if advice:
            for rstate, raction, change in self.rule(table, state, action, 1.0, advice, self.alpha):
                table.set(rstate, raction, table.q(rstate, raction) + change)
                credit.changes.append((rstate, raction, change, 0.0))
        self._next_id += 1
        self.history.append(credit)
        return credit

    def undo(self, table: QTable) -> Credit | None:
        """Take the last feedback event's effect off the table; None when there is nothing."""
        if not self.history:
            return None
        credit = self.history.pop()
        for rstate, raction, delta, share in credit.changes:
            table.set(rstate, raction, table.q(rstate, raction) - delta)
            if self.model is not None and share:
                self.model.add_user_reward(rstate, raction, -share)
        for rstate, raction in credit.shown:
            entry = table.entry(rstate, raction)
            if entry is not None and entry.shown > 0:
                entry.shown -= 1
        return credit
