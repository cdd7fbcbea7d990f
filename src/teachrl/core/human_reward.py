"""TAMER and COACH: learners from the person's reward alone, on the same relational states.

Users compare teachrl with these two ways of learning from a person's judgements, so they are
built here on teachrl's own representation, teacher and clock, and only the learning differs:

- **TAMER** (Knox and Stone, "Interactively shaping agents via human reinforcement", K-CAP
  2009): the robot learns a model H(s, a) of the reward the person gives, and acts greedily on
  it. Each credited step moves H(s, a) towards the reward, by its credit weight (TAMER's credit
  assignment over a reaction-time window, the same kernel as :mod:`teachrl.core.shaping`),
  and fits a linear model over the r-state's atoms on the same sample (TAMER's function
  approximator), which values the r-actions nobody judged. The task's reward is not used: the
  person's judgements are the only signal.
- **COACH** (MacGlashan et al., "Interactive learning from policy-dependent human feedback",
  ICML 2017): the robot's policy is a softmax over preferences θ(s, ·), and a judgement f is
  taken as the advantage of what was done: θ(s, ·) += step · w · f · ∇ log π(a | s), where
  ∇ log π(a | s) is 1 for a and minus π(b | s) for every r-action b. The credit weights w play
  the part of real-time COACH's eligibility trace over the person's delay. The robot samples
  from π while it learns; its greedy policy takes the most preferred r-action. A linear actor
  over the atoms (``generalize``) is built and measured, and off (:data:`COACH_GENERALIZES`).

Both keep their values in a :class:`~teachrl.core.qtable.QTable` (H for TAMER, θ for COACH), so
snapshots, tests and saved policies are those of rQ-learning. Neither uses demonstrations,
planning, the task's reward or the robot's questions. The session carries out a person's
commands (the robot moves as told), and each learner takes a command as *action advice*: a
judgement (:data:`TAMER_ADVICE`, :data:`COACH_ADVICE`) of the r-action named, by its own rule,
as TAMER with action advice and COACH's own feedback would take "do this".

>>> from teachrl.core.relational import Atom, RAction, RState
>>> s = RState.of([Atom("far")])
>>> up, down = RAction.parse("move(up)"), RAction.parse("move(down)")
>>> table = QTable()
>>> table.add(s, up); table.add(s, down)
True
True
>>> [d for _, _, d in tamer_rule(table, s, up, 0.5, 10.0, 0.2)]  # a tenth of the way to 10
[1.0]
>>> [round(d, 3) for _, _, d in coach_rule(table, s, up, 1.0, 10.0, 0.05)]  # pi = (0.5, 0.5)
[0.25, -0.25]
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from teachrl.core.qtable import QTable
from teachrl.core.relational import RAction, RState, Transition
from teachrl.core.rq import RQConfig, RQLearner
from teachrl.core.shaping import Change

TAMER_STEP = 1.0
"""TAMER's step size towards a credited reward: a step credited in full takes the reward it was
given. Chosen on the feedback benchmark's tuning seeds 100-103 (final policy 31% against 7%
with rQ-learning's 0.3, 29% against 18% without the linear model; ``docs/feedback.md``)."""
TAMER_GENERALIZES = True
"""TAMER's H is also a linear model over the r-states' atoms (teachrl's generalization), as
Knox and Stone's is over state features: it values r-actions nobody judged. Kept on a tie on
the tuning seeds (31% against 29%), because the original has one."""
COACH_STEP = 0.05
"""COACH's step size for θ, in the vocabulary's reward units ("good" is 10). Chosen on the same
tuning seeds among 0.01, 0.05 and 0.2 (final policy 6%, 11%, 5%)."""
TAMER_ADVICE = 50.0
"""The judgement a command is taken as by TAMER (action advice: "do this" is praise of the
r-action named, credited in full to it in the r-state the robot is in; without it a command
only moved the robot). Chosen on the tuning seeds of both tasks, the best mean of the two:
pick-and-place (the feedback benchmark's seeds 100-103, no demonstrations, 150 episodes, final
policy) and navigation (seeds 100-103, 40 episodes, the tuning rooms, mean over the families).
Among 10 ("good"), 50 ("very good") and 200: 72% and 84%, **92% and 82%**, 99% and 75%
(``docs/feedback.md``); 50 by 0.1 point over 200, whose large labels made some navigation runs
collapse."""
COACH_ADVICE = 200.0
"""The judgement a command is taken as by COACH, chosen the same way: 22% (pick-and-place
only), 44% and 87%, **51% and 85%**."""
COACH_GENERALIZES = False
"""COACH's preferences are also a linear model over the atoms (its linear actor, as the
original's over state features). Off: on the same tuning seeds the linear actor's final policy
was 3.5% against the table's 11% (steps 0.01 and 0.2: 5.8%, 1.8%), and 1.3% against 8.5% with a
teacher that only judges and never fades."""


def tamer_rule(
    table: QTable, state: RState, action: RAction, weight: float, reward: float, step: float
) -> list[Change]:
    """TAMER's update of H(s, a) for one credited step: towards ``reward`` by ``step * weight``.

    With a linear model over the r-state's atoms (the table's generalization), it is fitted on
    the same (s, a, reward, weight), as TAMER fits its function approximator, so the judgement
    reaches r-states nobody judged; an undo takes it off the table, not off that model."""
    if table.generalization is not None:
        table.generalization.fit(state, action, reward, weight)
    return [(state, action, step * weight * (reward - table.q(state, action)))]


def softmax(values: Sequence[float]) -> np.ndarray:
    """π over a row of preferences (shifted by its maximum, so large values do not overflow)."""
    v = np.asarray(values, dtype=float)
    e = np.exp(v - v.max())
    return np.asarray(e / e.sum())


def coach_rule(
    table: QTable, state: RState, action: RAction, weight: float, reward: float, step: float
) -> list[Change]:
    """COACH's update of θ(s, ·) for one credited step: the judgement times ∇ log π(a | s).

    With a linear model over the r-state's atoms (the table's generalization), the same
    gradient step moves that model's preferences too (COACH's linear actor), so the judgement
    reaches r-states nobody judged; an undo takes it off the table, not off that model."""
    row = table.row(state)
    if action not in row:
        row[action] = table.q(state, action)
    actions = list(row)
    pi = softmax([row[a] for a in actions])
    changes: list[Change] = [
        (state, b, step * weight * reward * ((1.0 if b == action else 0.0) - float(p)))
        for b, p in zip(actions, pi, strict=True)
    ]
    if table.generalization is not None:
        for _, b, delta in changes:
            table.generalization.nudge(state, b, delta)
    return changes


class HumanRewardLearner(RQLearner):
    """What TAMER and COACH share: a table the person's words alone change (judgements, and
    commands as advice).

    The task's reward and the r-transitions teach nothing (they only enter the r-actions the
    robot met into the table, so that its greedy policy knows them), and nothing is planned.
    With ``generalize``, the table's linear model over the atoms (fitted by the feedback rule)
    values the cells not judged yet. Subclasses choose while learning and give the shaper their
    update.
    """

    human_reward_only = True
    step: float = 1.0
    """The learner's step size (its own constant: :data:`TAMER_STEP`, :data:`COACH_STEP`)."""
    generalizes: bool = False
    """Whether it also keeps the linear model over the atoms, unless told otherwise."""

    def __init__(
        self, table: QTable | None = None, step: float | None = None, generalize: bool | None = None
    ) -> None:
        config = replace(
            RQConfig(),
            alpha=self.step if step is None else step,
            epsilon=0.0,
            epsilon_min=0.0,
            explore_new=0.0,
            planning_sweeps=0,
            seed_sweeps=0,
            episode_replay=False,
            generalize=self.generalizes if generalize is None else generalize,
        )
        super().__init__(config, table)

    def learn(self, t: Transition, weight: float = 1.0) -> float:
        """An r-transition only enters its cell: the person's reward comes through the shaper,
        and the task's teaches nothing. A cell valued by the linear model stays so until it is
        judged."""
        self.table.add(t.rstate, t.raction)
        return 0.0

    def replay(
        self,
        episode: Sequence[Transition],
        alpha: float | None = None,
        weights: Sequence[float] | None = None,
    ) -> int:
        """Replaying an episode (a demonstration's) only enters its cells."""
        for t in episode:
            self.learn(t)
        return len(episode)

    def end_episode(
        self, transitions: Sequence[Transition] = (), weights: Sequence[float] | None = None
    ) -> None:
        """Nothing to learn between episodes."""

    def choose(
        self,
        state: RState,
        rng: np.random.Generator,
        greedy: bool = False,
        candidates: Sequence[RAction] = (),
        restrict: bool = False,
    ) -> RAction | None:
        """While learning, the learner's own choice among the applicable r-actions
        (``candidates``), which all join the r-state's row; when ``greedy``, the most valued
        of those known here, ties broken at random (None when none is known)."""
        allowed = {c.atom for c in candidates} if (restrict or not greedy) else None
        table, atoms = self.table, self.atoms
        if not greedy:
            for c in candidates:
                if atoms is None:
                    table.add(state, c)
                elif table.entry(state, c) is None:
                    table.add_suggested(state, c, atoms.predict(state, c))
        row = {
            a: self.value(state, a)
            for a in table.actions(state)
            if allowed is None or a.atom in allowed
        }
        if not row:
            return None
        return greedy_pick(row, rng) if greedy else self.pick(row, rng)

    def value(self, state: RState, action: RAction) -> float:
        """The cell's value: its own once judged, the linear model's (when there is one) until
        then."""
        entry = self.table.entry(state, action)
        if entry is not None and not entry.suggested:
            return entry.q
        return (
            self.atoms.predict(state, action)
            if self.atoms is not None
            else self.table.q(state, action)
        )

    def pick(self, row: dict[RAction, float], rng: np.random.Generator) -> RAction:
        """The r-action to take while learning, from the applicable part of the row."""
        raise NotImplementedError


def greedy_pick(row: dict[RAction, float], rng: np.random.Generator) -> RAction:
    """The most valued r-action of ``row``, ties broken at random."""
    top = max(row.values())
    best = [a for a, v in row.items() if math.isclose(v, top, abs_tol=1e-12)]
    return best[int(rng.integers(len(best)))]


class TamerLearner(HumanRewardLearner):
    """TAMER: greedy on the learned model H of the person's reward (ties broken at random)."""

    feedback_rule = staticmethod(tamer_rule)
    step = TAMER_STEP
    generalizes = TAMER_GENERALIZES
    advice = TAMER_ADVICE

    def pick(self, row: dict[RAction, float], rng: np.random.Generator) -> RAction:
        return greedy_pick(row, rng)


class CoachLearner(HumanRewardLearner):
    """COACH: samples its softmax policy over the preferences θ while it learns."""

    feedback_rule = staticmethod(coach_rule)
    step = COACH_STEP
    generalizes = COACH_GENERALIZES
    advice = COACH_ADVICE

    def pick(self, row: dict[RAction, float], rng: np.random.Generator) -> RAction:
        actions = list(row)
        pi = softmax([row[a] for a in actions])
        return actions[int(rng.choice(len(actions), p=pi))]


LEARNERS: dict[str, type[HumanRewardLearner]] = {"tamer": TamerLearner, "coach": CoachLearner}
"""The human-reward learners by the name a condition gives them."""


__all__ = [
    "COACH_ADVICE",
    "COACH_GENERALIZES",
    "COACH_STEP",
    "LEARNERS",
    "TAMER_ADVICE",
    "TAMER_STEP",
    "CoachLearner",
    "HumanRewardLearner",
    "TamerLearner",
    "coach_rule",
    "tamer_rule",
]
