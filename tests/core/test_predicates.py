"""User-defined predicates, with and without variables, ground a frame into an r-state."""

import numpy as np
import pytest

from teachrl.core.predicates import Predicate, PredicateError, PredicateSet, predicate
from teachrl.core.relational import Atom


@predicate("near", "Thing")
def near(frame):  # type: ignore[no-untyped-def]
    return [(k,) for k, d in frame["dist"].items() if d < 1.0]


@predicate("holding")
def holding(frame):  # type: ignore[no-untyped-def]
    return bool(frame["holding"])


def test_predicates_with_variables_yield_one_atom_per_binding() -> None:
    preds = PredicateSet([near, holding])
    s = preds.rstate({"dist": {"cup": 0.5, "door": 3.0, "mug": 0.2}, "holding": False})
    assert str(s) == "near(cup) ∧ near(mug)"
    assert preds.names == ("near(Thing)", "holding")


def test_wrong_arity_and_duplicate_names_are_refused() -> None:
    bad = Predicate("p", ("A", "B"), lambda f: [("only-one",)])
    with pytest.raises(PredicateError, match=r"p\(A, B\) returned \('only-one',\): 1 arguments"):
        bad.atoms({})
    with pytest.raises(ValueError, match="duplicate"):
        PredicateSet([holding, holding])
    with pytest.raises(PredicateError, match="a bool, but it has variables"):
        Predicate("q", ("A",), lambda f: True).atoms({})


def test_a_numpy_bool_is_a_proposition_and_other_returns_are_named() -> None:
    near_enough = Predicate("close", (), lambda f: np.float64(f["d"]) < 1.5)
    assert near_enough.atoms({"d": 1.0}) == [Atom("close")] and near_enough.atoms({"d": 2}) == []
    rows = Predicate("near", ("A", "B"), lambda f: np.array([["a", "b"], ["b", "c"]]))
    assert rows.atoms({}) == [Atom("near", ("a", "b")), Atom("near", ("b", "c"))]  # numpy rows
    # A bare string would ground one atom per letter; None, a number or a list of strings
    # are no bindings: each is refused naming the predicate and what to return.
    for got, what in (
        ("east", "no list"),
        (None, "no list"),
        (3, "no list"),
        (["west"], "no tuple"),
    ):
        p = Predicate("goal", ("Dir",), lambda f, got=got: got)
        with pytest.raises(
            PredicateError, match=rf"goal\(Dir\) returned .*{what}.*\[\(\.\.\.,\)\]"
        ):
            p.atoms({})
