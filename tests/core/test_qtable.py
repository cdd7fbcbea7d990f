"""The Q-table: incremental cells, greedy rules, suggestions, JSON round trip."""

import pytest

from teachrl.core.generalization import AtomModel
from teachrl.core.qtable import QTable
from teachrl.core.relational import Atom, RAction, RState

S = RState.of([Atom("dist", ("h", "far")), Atom("side", ("h", "up"))])
T = RState.of([Atom("dist", ("h", "over"))])
UP, DOWN = RAction.parse("move(up)"), RAction.parse("move(down)")


def test_cells_are_built_incrementally_and_count_demonstrations() -> None:
    table = QTable()
    assert table.actions(S) == [] and S not in table
    assert table.add(S, DOWN, shown=True)
    assert not table.add(S, DOWN, shown=True)
    assert table.entry(S, DOWN).shown == 2  # type: ignore[union-attr]
    table.set(S, UP, -3.0)
    table.set(S, DOWN, 5.0)
    assert table.best(S) == (DOWN, 5.0)
    assert table.max_q(T) == 0.0
    assert table.size == 2 and len(table) == 1


def test_suggestions_rank_but_do_not_bootstrap() -> None:
    table = QTable()
    table.set(S, DOWN, 1.0)
    table.add_suggested(S, UP, 50.0)
    assert table.best(S) == (UP, 50.0)  # ranked, so it gets tried
    assert table.max_q(S) == 1.0  # but predecessors do not lean on it
    table.set(S, UP, 2.0)  # experience replaces the suggestion
    assert table.max_q(S) == 2.0


def test_rules_read_best_first() -> None:
    table = QTable()
    table.set(S, DOWN, 5.0)
    table.set(T, UP, 9.0)
    rules = table.rules()
    assert [str(r) for r in rules] == [
        "If dist(h, over) Then move(up)  (Q=9.00)",
        "If dist(h, far) ∧ side(h, up) Then move(down)  (Q=5.00)",
    ]


def test_json_round_trip_keeps_values_preconditions_and_generalization() -> None:
    table = QTable(generalization=AtomModel())
    pre = RState.of([Atom("side", ("h", "up"))])
    table.add(S, RAction(DOWN.atom, pre), shown=True)
    table.set(S, DOWN, 4.5)
    table.add_suggested(S, UP, 7.0)
    table.generalization.fit(S, DOWN, 4.5)  # type: ignore[union-attr]
    back = QTable.from_dict(table.to_dict())
    assert back.to_dict() == table.to_dict()
    assert back.actions(S)[0].preconditions == pre
    assert back.entry(S, UP).suggested  # type: ignore[union-attr]
    assert back.generalization.predict(S, DOWN) == table.generalization.predict(S, DOWN)  # type: ignore[union-attr]


def test_rules_skip_untried_suggestions() -> None:
    table = QTable()
    table.set(S, DOWN, 1.0)
    table.add_suggested(S, UP, 120.0)
    table.add_suggested(T, UP, 5.0)
    assert [(str(r.raction), r.q) for r in table.rules()] == [("move(down)", 1.0)]


def test_a_copy_and_a_saved_table_break_ties_as_the_table_does() -> None:
    # Ties go to the r-action entered first; "move(up)" entered after "move(down)" sorts
    # after it by name, so enter them the other way round: a copy that sorted its rows
    # would choose another r-action than the learned table (snapshots are copies).
    table = QTable()
    table.set(S, UP, 3.0)
    table.set(S, DOWN, 3.0)
    assert table.best(S) == (UP, 3.0)
    assert table.copy().best(S) == (UP, 3.0)
    assert QTable.from_dict(table.to_dict()).best(S) == (UP, 3.0)
    assert [r.raction for r in table.copy().rules()] == [UP]


def test_the_generalization_rate_may_be_one_is_checked_and_kept() -> None:
    """A rate of 1 (the bound the docstring allows) fits a target in one step; rates outside
    (0, 1] are refused; a saved model keeps its own rate."""
    model = AtomModel(1.0)
    model.fit(S, UP, 6.0)
    assert model.predict(S, UP) == pytest.approx(6.0)
    for bad in (0.0, -0.1, 1.5):
        with pytest.raises(ValueError):
            AtomModel(bad)
    assert AtomModel.from_dict(AtomModel(0.7).to_dict()).rate == 0.7


def test_generalization_ranks_supported_rules_best_first() -> None:
    """A rule is supported only when all its preconditions were seen with it; the supported
    ones are ranked, best first, and an unsupported one only when nothing else is known."""
    model = AtomModel(1.0)
    up = RAction(UP.atom, RState.of([Atom("side", ("h", "up"))]))
    down = RAction(DOWN.atom, RState.of([Atom("side", ("h", "up")), Atom("dist", ("h", "over"))]))
    left = RAction(Atom("move", ("left",)), RState.of([Atom("dist", ("h", "far"))]))
    for action, target in ((up, 1.0), (down, 9.0), (left, 5.0)):
        model.fit(S, action, target)
    assert model.supported(up) and not model.supported(down)
    ranked = model.rank(S, [up, down, left, RAction.parse("grasp")])
    assert [a for a, _ in ranked] == [left, up]
    assert [v for _, v in ranked] == pytest.approx([5.0, 1.0])
    assert [a for a, _ in model.rank(S, [down])] == [down]
