"""The pure core: predicates, relational abstraction, Q-table, rQ-learner, blending, vocabulary,
reward shaping and demonstrations. Standard library and numpy only; no I/O, clocks or devices."""

from teachrl.core.predicates import (
    Frame,
    Predicate,
    PredicateError,
    PredicateSet,
    TaskDefinitionError,
    predicate,
)
from teachrl.core.qtable import QTable, Rule
from teachrl.core.relational import Atom, RAction, RState, Transition, parse_atom
from teachrl.core.rq import RQConfig, RQLearner

__all__ = [
    "Atom",
    "Frame",
    "Predicate",
    "PredicateError",
    "PredicateSet",
    "QTable",
    "RAction",
    "RQConfig",
    "RQLearner",
    "RState",
    "Rule",
    "TaskDefinitionError",
    "Transition",
    "parse_atom",
    "predicate",
]
