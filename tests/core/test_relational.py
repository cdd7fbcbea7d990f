"""Atoms, r-states and r-actions: canonical, hashable, printable, parseable."""

import pytest

from teachrl.core.relational import Atom, RAction, RState, parse_atom


def test_rstate_is_canonical_and_prints_as_conjunction() -> None:
    a = RState.of([Atom("doors_detected", ("right", "close")), Atom("place", ("in-room",))])
    b = RState.of([Atom("place", ("in-room",)), Atom("doors_detected", ("right", "close"))])
    assert a == b and hash(a) == hash(b)
    assert str(a) == "doors_detected(right, close) ∧ place(in-room)"
    assert RState.parse(str(a)) == a


def test_parse_atom_rejects_garbage() -> None:
    assert parse_atom(" move( up ) ") == Atom("move", ("up",))
    assert parse_atom("holding") == Atom("holding")
    for bad in ("", "move(", "move(up,,)", "9lives", "a(b c)"):
        with pytest.raises(ValueError):
            parse_atom(bad)


def test_raction_equality_ignores_preconditions_but_applicability_uses_them() -> None:
    pre = RState.of([Atom("holding")])
    a = RAction(Atom("move", ("up",)), pre)
    assert a == RAction.parse("move(up)")
    assert a.applicable(RState.of([Atom("holding"), Atom("x")]))
    assert not a.applicable(RState.of([Atom("x")]))


def test_value_reads_the_last_argument() -> None:
    s = RState.of([Atom("dist", ("h", "far")), Atom("dist", ("w", "over"))])
    assert s.value("dist", "w") == "over"
    assert s.value("dist", "d") is None


def test_parse_atom_takes_empty_parentheses_hyphenated_names_and_numeric_arguments() -> None:
    """``move()`` is ``move``; a name may hold a hyphen, an argument a sign or a decimal point."""
    assert parse_atom("move()") == Atom("move")
    assert parse_atom("in-room") == Atom("in-room")
    assert parse_atom("at(0.5, +x)") == Atom("at", ("0.5", "+x"))


def test_an_rstate_has_no_duplicates_and_the_empty_one_round_trips_as_top() -> None:
    """The same atom twice is one atom; the empty r-state prints and parses as ``⊤``."""
    holding = Atom("holding")
    assert RState.of([holding, holding]) == RState.of([holding])
    assert len(RState.of([holding, holding])) == 1
    assert str(RState(())) == "⊤"
    assert RState.parse("⊤") == RState(()) == RState.parse("  ")


def test_an_raction_applies_where_the_state_is_exactly_its_preconditions() -> None:
    """Preconditions that are the whole state hold in it (a subset, not a proper one)."""
    pre = RState.of([Atom("holding")])
    assert RAction(Atom("move", ("up",)), pre).applicable(pre)


def test_value_needs_the_whole_prefix_and_one_argument_after_it() -> None:
    """``value(name)`` of a two-argument atom is None: the prefix must leave one argument."""
    s = RState.of([Atom("dist", ("h", "far"))])
    assert s.value("dist") is None
    assert s.value("dist", "h", "far") is None
    assert s.value("dist", "h") == "far"
