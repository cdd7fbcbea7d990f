"""The experimental conditions of the paper's section 4, by name.

- ``rl``: reinforcement learning alone;
- ``hd-rl``: human demonstrations, then RL;
- ``hd-rl-fb``: demonstrations, then RL with the user's feedback;
- ``hd-s-rl``: demonstrations, then RL with simulated practice before the first real episode and
  between them;
- ``hd-s-rl-fb``: the same with the user's feedback (the paper's HD+S+RL+FB);
- ``rl-fb``: RL with the user's feedback but no demonstrations (the paper's "interventions with
  and without demonstrations" compares it with ``hd-rl-fb``).

This is the one table of conditions: ``teachrl learn``, the console and the paper experiment
(:mod:`teachrl.experiments.paper`, which only chooses which of them to run and in what order)
all read it.
"""

from __future__ import annotations

from dataclasses import dataclass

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


CONDITIONS: dict[str, Condition] = {
    c.name: c
    for c in (
        Condition("rl", False, False, False, "RL"),
        Condition("hd-rl", True, False, False, "HD + RL"),
        Condition("hd-rl-fb", True, False, True, "HD + RL + FB"),
        Condition("hd-s-rl", True, True, False, "HD + S + RL"),
        Condition("hd-s-rl-fb", True, True, True, "HD + S + RL + FB"),
        Condition("rl-fb", False, False, True, "RL + FB"),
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
