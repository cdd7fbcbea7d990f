"""Tests of policies as versioned JSON: round trips and every refusal."""

from __future__ import annotations

import json
import os

import pytest

from teachrl.core.predicates import PredicateSet, predicate
from teachrl.core.qtable import QTable
from teachrl.core.relational import Atom, RAction, RState
from teachrl.errors import UserError
from teachrl.storage.policies import VERSION, load_policy, save_policy
from teachrl.tasks import get_task


@pytest.fixture
def task():
    return get_task("pickplace")


@pytest.fixture
def table() -> QTable:
    table = QTable(initial_q=0.5)
    s1 = RState.of(
        [Atom("dist", ("h", "far")), Atom("gripper", ("open",)), Atom("side", ("h", "up"))]
    )
    s2 = RState.of([Atom("holding"), Atom("dist", ("w", "over"))])
    down, grasp = RAction.parse("move(down)"), RAction.parse("grasp")
    table.add(s1, down, shown=True)
    table.set(s1, down, 12.25)
    table.set(s1, grasp, -3.0)
    table.set(s2, RAction.parse("move(left)"), 99.125)
    table.add_state(RState.of([Atom("gripper", ("closed",))]))  # a state with no actions yet
    return table


def test_round_trip_restores_the_table_and_meta(tmp_path, table, task):
    path = save_policy(
        tmp_path / "sub" / "policy.json", table, task, {"condition": "hd-rl", "seed": 3}
    )
    loaded, meta = load_policy(path, task)
    assert loaded.to_dict() == table.to_dict()
    assert [str(r) for r in loaded.rules()] == [str(r) for r in table.rules()]
    assert meta["condition"] == "hd-rl" and meta["seed"] == 3
    assert "date" in meta and "teachrl" in meta
    doc = json.loads(path.read_text())
    assert doc["version"] == VERSION and doc["task"] == "pickplace"
    assert doc["predicates"] == list(task.predicates.names)


def test_write_is_atomic_and_leaves_no_temporary_file(tmp_path, table, task, monkeypatch):
    path = save_policy(tmp_path / "p.json", table, task)
    before = path.read_text()

    def killed(*args: object) -> None:
        raise KeyboardInterrupt  # the process dies between writing and renaming

    monkeypatch.setattr(os, "replace", killed)
    table.set(next(iter(table.states())), RAction.parse("move(up)"), 1.0)
    with pytest.raises(KeyboardInterrupt):
        save_policy(path, table, task)
    assert path.read_text() == before
    assert [p.name for p in tmp_path.iterdir()] == ["p.json"]


def test_file_gets_the_usual_permissions(tmp_path, table, task):
    path = save_policy(tmp_path / "p.json", table, task)
    mask = os.umask(0)
    os.umask(mask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~mask


def _rewrite(path, **changes):
    doc = json.loads(path.read_text())
    doc.update(changes)
    path.write_text(json.dumps(doc))


def test_policy_of_another_task_is_refused(tmp_path, table, task):
    path = save_policy(tmp_path / "p.json", table, task)
    _rewrite(path, task="navigation")
    with pytest.raises(UserError, match="a policy for task 'navigation', not 'pickplace'"):
        load_policy(path, task)


class OtherPredicatesTask:
    """Pick-and-place by name, but abstracted with other predicates."""

    name = "pickplace"
    predicates = PredicateSet([predicate("holding")(lambda f: True)])


def test_policy_with_other_predicates_is_refused(tmp_path, table, task):
    path = save_policy(tmp_path / "p.json", table, task)
    with pytest.raises(UserError, match="learned with other predicates"):
        load_policy(path, OtherPredicatesTask())


def test_future_version_is_refused(tmp_path, table, task):
    path = save_policy(tmp_path / "p.json", table, task)
    _rewrite(path, version=VERSION + 1)
    with pytest.raises(UserError, match=f"version {VERSION + 1} is newer"):
        load_policy(path, task)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ('{"format": "teachrl-policy", "version": 1, "task": "pick', "corrupt policy file"),
        ("[1, 2, 3]", "not a teachrl policy file"),
        ('{"format": "teachrl-policy", "version": "one"}', "bad version"),
        ("\x00\x01", "corrupt policy file"),
        ("", "empty policy file"),
        (" \n", "empty policy file"),
    ],
)
def test_corrupt_file_is_refused_on_one_line(tmp_path, task, text, message):
    path = tmp_path / "p.json"
    path.write_text(text)
    with pytest.raises(UserError, match=message) as info:
        load_policy(path, task)
    assert "\n" not in str(info.value)


def test_corrupt_table_is_refused(tmp_path, table, task):
    path = save_policy(tmp_path / "p.json", table, task)
    _rewrite(path, table={"states": [{"rstate": ["not an atom ("], "actions": []}]})
    with pytest.raises(UserError, match="corrupt policy table"):
        load_policy(path, task)


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda t: t.update(initial_q=float("inf")), "initial Q = inf"),
        (lambda t: t["states"][0]["actions"][0].update(updates=-1), "a negative count"),
        (lambda t: t.update(states=[{"rstate": "(", "actions": []}]), "a list of atoms"),
        (lambda t: t.pop("states"), "no 'states' list"),
        (
            lambda t: t.update(generalization={"weights": [["fly(up)", None, 1.0]]}),
            "the generalization has r-action fly(up)",
        ),
        (
            lambda t: t.update(generalization={"weights": [["move(up)", None, float("nan")]]}),
            "the generalization has a weight that is not finite",
        ),
        (
            lambda t: t["states"][0].update(rstate=["side(h)"]),
            "r-state atom side(h) is none of task pickplace's predicates",
        ),
    ],
    ids=[
        "infinite initial Q",
        "negative updates",
        "r-state a string",
        "no states",
        "fly",
        "generalization NaN",
        "predicate of the wrong arity",
    ],
)
def test_a_table_edited_out_of_shape_is_refused_naming_what(tmp_path, table, task, edit, message):
    """Each loaded before with exit code 0, or was refused as a KeyError or "not an atom: '('"."""
    path = save_policy(tmp_path / "p.json", table, task)
    doc = json.loads(path.read_text())
    edit(doc["table"])
    path.write_text(json.dumps(doc))
    with pytest.raises(UserError, match="corrupt policy table") as info:
        load_policy(path, task)
    assert message in str(info.value) and "\n" not in str(info.value)


def test_missing_file_is_refused(tmp_path, task):
    with pytest.raises(UserError, match="no such policy file"):
        load_policy(tmp_path / "nope.json", task)
