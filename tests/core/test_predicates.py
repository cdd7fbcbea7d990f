"""User-defined predicates, with and without variables, ground a frame into an r-state."""

import pytest

from teachrl.core.predicates import Predicate, PredicateSet, predicate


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
    with pytest.raises(ValueError, match="returned 1 arguments"):
        bad.atoms({})
    with pytest.raises(ValueError, match="duplicate"):
        PredicateSet([holding, holding])
    with pytest.raises(TypeError):
        Predicate("q", ("A",), lambda f: True).atoms({})
