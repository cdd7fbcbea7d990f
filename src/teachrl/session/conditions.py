"""The experimental conditions of the paper's section 4, by name.

- ``rl``: reinforcement learning alone;
- ``hd-rl``: human demonstrations, then RL;
- ``hd-rl-fb``: demonstrations, then RL with the user's feedback;
- ``hd-s-rl``: demonstrations, then RL with simulated practice before the first real episode and
  between them;
- ``hd-s-rl-fb``: the same with the user's feedback (the paper's HD+S+RL+FB);
- ``rl-fb``: RL with the user's feedback but no demonstrations (the paper's "interventions with
  and without demonstrations" compares it with ``hd-rl-fb``);
- ``tamer`` and ``coach``: not the paper's; the two learners from a person's words alone
  (judgements, and commands as advice) that users compare teachrl with
  (:mod:`teachrl.core.human_reward`), on the same r-states, with the same teacher and clock as
  ``rl-fb``.

This is the one table of conditions: ``teachrl learn``, the console and the paper experiment
(:mod:`teachrl.experiments.paper`, which only chooses which of them to run and in what order)
all read it.
"""

from __future__ import annotations

from dataclasses import dataclass

from teachrl.core.human_reward import LEARNERS
from teachrl.core.qtable import QTable
from teachrl.core.rq import RQConfig, RQLearner
from teachrl.errors import UserError


@dataclass(frozen=True)
class Condition:
    """Which of the paper's ingredients a learning run uses."""

    name: str
    demonstrations: bool
    simulation: bool
    feedback: bool
    label: str
    """How the paper's Figure 5 names it."""
    learner: str = "rq"
    """``rq`` (rQ-learning), or a learner of :data:`teachrl.core.human_reward.LEARNERS`."""


CONDITIONS: dict[str, Condition] = {
    c.name: c
    for c in (
        Condition("rl", False, False, False, "RL"),
        Condition("hd-rl", True, False, False, "HD + RL"),
        Condition("hd-rl-fb", True, False, True, "HD + RL + FB"),
        Condition("hd-s-rl", True, True, False, "HD + S + RL"),
        Condition("hd-s-rl-fb", True, True, True, "HD + S + RL + FB"),
        Condition("rl-fb", False, False, True, "RL + FB"),
        Condition("tamer", False, False, True, "TAMER", "tamer"),
        Condition("coach", False, False, True, "COACH", "coach"),
    )
}


def get_condition(name: str) -> Condition:
    """The condition called ``name``, or a :class:`UserError` listing the valid ones."""
    try:
        return CONDITIONS[name]
    except KeyError:
        raise UserError(
            f"unknown condition {name!r}; choose from {', '.join(CONDITIONS)}"
        ) from None


def policy_learner(meta: dict[str, object]) -> str:
    """The learner whose greedy choice a saved policy acts with: its condition's (a TAMER
    policy breaks ties as TAMER does), rQ-learning's for any other file."""
    condition = CONDITIONS.get(str(meta.get("condition")))
    return condition.learner if condition is not None else "rq"


LEARNER_KINDS = ("rq", *LEARNERS)
"""What :attr:`Condition.learner` may name: rQ-learning, or a learner from a person's words
alone."""


def make_learner(kind: str, rq: RQConfig, table: QTable | None = None) -> RQLearner:
    """The learner a condition names (:attr:`Condition.learner`), around ``table`` when given;
    ``rq`` configures rQ-learning (TAMER and COACH have their own step sizes)."""
    if kind == "rq":
        return RQLearner(rq, table)
    return LEARNERS[kind](table)
