"""The Q-table: incremental cells, greedy rules, suggestions, JSON round trip."""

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
