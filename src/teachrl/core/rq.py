"""rQ-learning: Q-learning over relational states and actions (Algorithm 2 of the paper).

The learner is pure: it chooses r-actions and updates the :class:`~teachrl.core.qtable.QTable`
from transitions it is given. Turning an r-action into a primitive action, stepping the robot and
asking a teacher are the session's job (:mod:`teachrl.session.loop`).

Worked example of one update (alpha=0.5, gamma=0.9): Q(s,a)=0, r=-1, max Q(s')=10, so
Q(s,a) <- 0 + 0.5 * (-1 + 0.9 * 10 - 0) = 4.0.

>>> import numpy as np
>>> from teachrl.core.relational import Atom, RAction, RState
>>> s, s2 = RState.of([Atom("a")]), RState.of([Atom("b")])
>>> up = RAction.parse("move(up)")
>>> learner = RQLearner(RQConfig(alpha=0.5, gamma=0.9))
>>> learner.table.set(s2, up, 10.0)
>>> learner.update(s, up, -1.0, s2, terminal=False)  # the TD error
8.0
>>> learner.table.q(s, up)
4.0
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from teachrl.core.generalization import AtomModel
from teachrl.core.model import RelationalModel
from teachrl.core.qtable import QTable
from teachrl.core.relational import RAction, RState, Transition
from teachrl.core.shaping import additive_rule


@dataclass(frozen=True)
class RQConfig:
    """Hyper-parameters of rQ-learning."""

    alpha: float = 0.3
    """Learning rate."""
    gamma: float = 0.98
    """Discount rate."""
    epsilon: float = 0.1
    """Probability of a random known r-action instead of the greedy one (epsilon-greedy)."""
    epsilon_decay: float = 0.97
    """Multiplier applied to epsilon after every real episode."""
    epsilon_min: float = 0.01
    """Floor of the decayed epsilon."""
    explore_new: float = 0.02
    """Probability, in a known r-state, of trying a random primitive action (perhaps a new
    r-action)."""
    initial_q: float = 0.0
    """Value of a new cell."""
    demo_replays: int = 2
    """How many times each demonstration is replayed as a tried episode when seeding."""
    demo_alpha: float = 1.0
    """Learning rate of the demonstration replays: 1 seeds each demonstrated pair with the
    discounted return that followed it (the paper seeds Q-values from the demonstrations)."""
    backward_replay: bool = True
    """Replay demonstrations from their last step to their first, which propagates the goal
    reward through a whole demonstration in one pass (forward replay needs one pass per step)."""
    episode_replay: bool = True
    """After each real episode, replay its transitions once more, last first. Beyond the paper:
    the goal reward then reaches every step of a successful episode at once."""
    planning_sweeps: int = 3
    """Planning sweeps over the empirical relational model after every episode (beyond the
    paper, see :mod:`teachrl.core.model`); 0 is the paper's plain rQ-learning."""
    seed_sweeps: int = 30
    """Planning sweeps after seeding from demonstrations (when planning is on)."""
    planning_rate: float = 1.0
    """Step size of a planning sweep towards the model's backup."""
    generalize: bool = True
    """Fit a linear model over the r-states' atoms (:mod:`teachrl.core.generalization`) that
    values r-actions never tried in an r-state, so policies apply to new instances."""
    generalize_rate: float = 0.3
    """Step size of the generalization model."""
    blend: bool = False
    """Blend the best discrete actions of different directions into one continuous action."""
    blend_k: int = 3
    """At most this many discrete actions are blended."""

    def __post_init__(self) -> None:
        if not 0 < self.alpha <= 1:
            raise ValueError(f"alpha must be in (0, 1], got {self.alpha}")
        if not 0 <= self.gamma <= 1:
            raise ValueError(f"gamma must be in [0, 1], got {self.gamma}")
        if not 0 < self.demo_alpha <= 1:
            raise ValueError(f"demo_alpha must be in (0, 1], got {self.demo_alpha}")
        for name in ("epsilon", "epsilon_min", "explore_new"):
            value = getattr(self, name)
            if not 0 <= value <= 1:
                raise ValueError(f"{name} must be in [0, 1], got {value}")
        if not 0 < self.epsilon_decay <= 1:
            raise ValueError(f"epsilon_decay must be in (0, 1], got {self.epsilon_decay}")
        if not 0 < self.generalize_rate <= 1:
            raise ValueError(f"generalize_rate must be in (0, 1], got {self.generalize_rate}")
        if self.planning_sweeps < 0 or self.seed_sweeps < 0 or not 0 < self.planning_rate <= 1:
            raise ValueError("planning sweeps must be >= 0 and planning_rate in (0, 1]")
        if self.demo_replays < 0 or self.blend_k < 1:
            raise ValueError("demo_replays must be >= 0 and blend_k >= 1")


class RQLearner:
    """rQ-learning with epsilon-greedy choice among the r-actions known in each r-state."""

    feedback_rule = staticmethod(additive_rule)
    """How a qualifier's credited share changes the table: dynamic reward shaping's addition
    (the human-reward learners of :mod:`teachrl.core.human_reward` give their own)."""
    human_reward_only = False
    """True for a learner of the person's judgements alone: it never asks what to do, and a
    command is not learned as a demonstration: it moves the robot, and is judged as
    :attr:`advice` says."""
    advice = 0.0
    """The judgement a command is taken as, for a learner of judgements alone (rQ-learning
    takes a command as a demonstration, with its margin, instead)."""

    def __init__(self, config: RQConfig | None = None, table: QTable | None = None) -> None:
        self.config = config or RQConfig()
        self.table = table if table is not None else QTable(self.config.initial_q)
        self.epsilon = self.config.epsilon
        self.model = (
            RelationalModel() if self.config.planning_sweeps or self.config.seed_sweeps else None
        )
        if self.config.generalize and self.table.generalization is None:
            self.table.generalization = AtomModel(self.config.generalize_rate)

    @property
    def atoms(self) -> AtomModel | None:
        """The generalization model; it belongs to the table, so a saved policy keeps it."""
        return self.table.generalization

    def choose(
        self,
        state: RState,
        rng: np.random.Generator,
        greedy: bool = False,
        candidates: Sequence[RAction] = (),
        restrict: bool = False,
    ) -> RAction | None:
        """Choose an r-action in ``state``, epsilon-greedily (a persistently exciting policy).

        The random pick is among the r-actions known in ``state`` and the applicable
        ``candidates`` (so learning from scratch can find actions nobody showed). Returns None
        when the robot does not know what to do: nothing known or applicable (the session then
        asks the teacher or tries a random primitive), or, with probability ``explore_new``, to
        try a primitive action outside the known ones.

        With ``restrict``, known r-actions whose action is not among ``candidates`` (the
        applicable ones) are never chosen: a mistake in a demonstration or a misheard command
        ("release" while carrying) stays in the table, valued, but the robot does not repeat it.
        """
        actions = self.table.actions(state)
        allowed = {c.atom for c in candidates} if restrict else None
        if allowed is not None:
            actions = [a for a in actions if a.atom in allowed]
        if greedy:  # the learned policy: what experience supports, suggestions only when alone
            if not actions:
                return None
            tried = [a for a in actions if not self.table.entry(state, a).suggested]  # type: ignore[union-attr]
            row = self.table.row(state)
            return max(tried or actions, key=lambda a: row[a])
        if self.config.explore_new and rng.random() < self.config.explore_new:
            return None
        if rng.random() < self.epsilon:
            pool = list(dict.fromkeys([*actions, *candidates]))
            if pool:
                return pool[int(rng.integers(len(pool)))]
        best = self.table.best(state, allowed)
        return None if best is None else best[0]

    def update(
        self,
        state: RState,
        action: RAction,
        reward: float,
        next_state: RState,
        terminal: bool,
        weight: float = 1.0,
        alpha: float | None = None,
        steps: int = 1,
    ) -> float:
        """Apply the Q-learning update to Q(s, a), scaled by ``weight``; return the TD error."""
        config = self.config
        entry = self.table.cell(state, action)
        q = entry.q
        future = 0.0 if terminal else config.gamma**steps * self.table.max_q(next_state)
        delta = reward + future - q
        entry.q = q + (config.alpha if alpha is None else alpha) * weight * delta
        entry.updates += 1
        entry.suggested = False
        if self.atoms is not None and self.model is None:
            # Without planning, generalization learns here; with it, from the planning backups,
            # which visit every tried cell once per episode and keep this hot path short.
            self.atoms.fit(state, action, q + delta, weight)
        return delta

    def suggest(self, state: RState, candidates: Sequence[RAction]) -> dict[RAction, float]:
        """Values, from generalization, for candidates not experienced in ``state`` (untried
        ones, and earlier suggestions, whose values are refreshed)."""
        atoms = self.atoms
        if atoms is None:
            return {}
        tried = {
            a
            for a in self.table.actions(state)
            if not self.table.entry(state, a).suggested  # type: ignore[union-attr]
        }
        return {a: v for a, v in atoms.rank(state, candidates) if a not in tried}

    def knows(self, state: RState, candidates: Sequence[RAction]) -> bool:
        """True when a learned rule whose preconditions were all seen in training applies to
        one of ``candidates`` in ``state``: the robot need not ask what to do there."""
        atoms = self.atoms
        return atoms is not None and any(atoms.known(a) and atoms.supported(a) for a in candidates)

    def learn(self, t: Transition, weight: float = 1.0) -> float:
        """Learn from one experienced r-transition: the Q update, and the model when planning."""
        if self.model is not None:
            self.model.add(t)
        return self.update(
            t.rstate, t.raction, t.reward, t.next_rstate, t.terminal, weight, steps=t.steps
        )

    def plan(self, sweeps: int | None = None) -> None:
        """Planning sweeps over the empirical model (no-op when planning is off)."""
        n = self.config.planning_sweeps if sweeps is None else sweeps
        if self.model is not None and n > 0:
            fit = self.atoms.fit if self.atoms is not None else None
            self.model.sweep(self.table, self.config.gamma, n, self.config.planning_rate, fit)

    def seed_from_demonstrations(self, episodes: Iterable[Sequence[Transition]]) -> int:
        """Seed the table from demonstrations; return the number of transitions replayed.

        Every (r-state, r-action) pair people showed enters the table (counted as shown), so the
        search is focused on them; then each demonstration is replayed as a tried episode.
        """
        episodes = [list(ep) for ep in episodes]
        for ep in episodes:
            for t in ep:
                self.table.add(t.rstate, t.raction, shown=True)
                self.table.add_state(t.next_rstate)
                if self.model is not None:
                    self.model.add(t, shown=True)
        count = 0
        for _ in range(self.config.demo_replays):
            for ep in episodes:
                count += self.replay(ep, self.config.demo_alpha)
        self.plan(self.config.seed_sweeps)
        return count

    def replay(
        self,
        episode: Sequence[Transition],
        alpha: float | None = None,
        weights: Sequence[float] | None = None,
    ) -> int:
        """Replay an episode's transitions (last first when ``backward_replay``); return the
        count."""
        order = (
            range(len(episode) - 1, -1, -1) if self.config.backward_replay else range(len(episode))
        )
        for i in order:
            t = episode[i]
            w = 1.0 if weights is None else weights[i]
            self.update(t.rstate, t.raction, t.reward, t.next_rstate, t.terminal, w, alpha, t.steps)
        return len(episode)

    def end_episode(
        self, transitions: Sequence[Transition] = (), weights: Sequence[float] | None = None
    ) -> None:
        """Learning between episodes: replay the episode, plan, and decay epsilon."""
        if self.config.episode_replay and transitions:
            self.replay(transitions, weights=weights)
        self.plan()
        self.epsilon = max(self.config.epsilon_min, self.epsilon * self.config.epsilon_decay)
