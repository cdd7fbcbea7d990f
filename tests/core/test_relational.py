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
