"""Property-based tests of the readers a user feeds files to: motion-capture CSV, policies,
vocabularies. Whatever the bytes, a reader returns a valid value or raises one
:class:`~teachrl.errors.UserError` of one line; never another exception.
"""

from __future__ import annotations

import json
import math
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from teachrl.core.qtable import QTable
from teachrl.core.relational import RAction, RState, parse_atom
from teachrl.errors import UserError
from teachrl.storage.datasets import load_mocap_csv, mocap_columns
from teachrl.storage.policies import load_policy, save_policy
from teachrl.storage.vocabulary import default_vocabulary_text, load_vocabulary
from teachrl.tasks import get_task

EXAMPLE = Path(str(resources.files("teachrl") / "data" / "example_mocap.csv"))
FUZZ = settings(
    max_examples=120,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)

json_values = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(min_value=-(2**70), max_value=2**70)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=12),
    lambda children: (
        st.lists(children, max_size=4) | st.dictionaries(st.text(max_size=8), children, max_size=4)
    ),
    max_leaves=12,
)


def read_or_refuse(reader: Any, path: Path) -> Any:
    """The reader's value, or None when it refused the file with a one-line UserError."""
    try:
        return reader(path)
    except UserError as exc:
        assert "\n" not in str(exc), str(exc)
        return None


# -- motion-capture CSV ---------------------------------------------------------------------
example_lines = EXAMPLE.read_text().splitlines()


@FUZZ
@given(
    edits=st.lists(
        st.tuples(
            st.integers(0, len(example_lines) - 1),
            st.integers(0, 12),
            st.text(max_size=10) | st.sampled_from(["nan", "inf", "-1e400", "", "1e308", "0x1"]),
        ),
        min_size=1,
        max_size=6,
    ),
    drop=st.sets(st.integers(0, len(example_lines) - 1), max_size=30),
)
def test_an_edited_csv_loads_or_is_refused_on_one_line(
    tmp_path: Path, edits: list[tuple[int, int, str]], drop: set[int]
) -> None:
    lines = [line.split(",") for line in example_lines]
    for row, column, text in edits:
        cells = lines[row]
        cells[column % len(cells)] = text
    kept = [",".join(cells) for i, cells in enumerate(lines) if i not in drop]
    path = tmp_path / "edited.csv"
    path.write_text("\n".join(kept), encoding="utf-8", errors="surrogatepass")
    trace = read_or_refuse(load_mocap_csv, path)
    if trace is not None:
        assert len(trace.frames) == len(trace.actions) + 1 >= 3
        assert all(
            np.isfinite(f["gripper"]).all() and np.isfinite(f["object"]).all() for f in trace.frames
        )
        assert all(b > a for a, b in zip(trace.times, trace.times[1:], strict=False))


@FUZZ
@given(data=st.binary(max_size=400))
def test_any_bytes_as_csv_are_refused_on_one_line(tmp_path: Path, data: bytes) -> None:
    path = tmp_path / "noise.csv"
    path.write_bytes(data)
    assert read_or_refuse(load_mocap_csv, path) is None  # 400 random bytes are no demonstration


@FUZZ
@given(
    steps=st.lists(
        st.lists(st.floats(-2, 2, allow_nan=False), min_size=9, max_size=9),
        min_size=3,
        max_size=12,
    )
)
def test_a_well_formed_csv_loads_every_frame(tmp_path: Path, steps: list[list[float]]) -> None:
    rows = [",".join(mocap_columns("pickplace")[0])]
    rows += [",".join([f"{0.04 * i:.2f}", *map(repr, row)]) for i, row in enumerate(steps)]
    path = tmp_path / "good.csv"
    path.write_text("\n".join(rows))
    trace = load_mocap_csv(path)
    assert len(trace.frames) == len(steps)
    assert np.allclose(trace.frames[-1]["gripper"], steps[-1][:3])


# -- policies -------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def policy_doc(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    task = get_task("pickplace")
    table = QTable()
    state = RState.of([parse_atom("side(x, left)"), parse_atom("dist(x, far)")])
    table.add(state, RAction(parse_atom("move(right)"), state))
    table.set(state, RAction(parse_atom("move(right)"), state), 3.5)
    path = save_policy(tmp_path_factory.mktemp("p") / "p.json", table, task)
    doc: dict[str, Any] = json.loads(path.read_text())
    return doc


def _paths(doc: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    """Every path to a value inside a JSON document."""
    found = [prefix]
    if isinstance(doc, dict):
        for key, value in doc.items():
            found += _paths(value, (*prefix, key))
    elif isinstance(doc, list):
        for i, value in enumerate(doc):
            found += _paths(value, (*prefix, i))
    return found


@FUZZ
@given(data=st.data())
def test_an_edited_policy_loads_or_is_refused_on_one_line(
    tmp_path: Path, policy_doc: dict[str, Any], data: st.DataObject
) -> None:
    doc = json.loads(json.dumps(policy_doc))
    for _ in range(data.draw(st.integers(1, 3))):
        paths = [p for p in _paths(doc) if p]
        where = data.draw(st.sampled_from(paths))
        parent = doc
        for key in where[:-1]:
            parent = parent[key]
        parent[where[-1]] = data.draw(json_values)
    path = tmp_path / "edited.json"
    path.write_text(json.dumps(doc))
    task = get_task("pickplace")
    loaded = read_or_refuse(lambda p: load_policy(p, task), path)
    if loaded is not None:
        table, meta = loaded
        assert isinstance(meta, dict)
        known = {a.atom.name for a in task.actions}
        assert math.isfinite(table.initial_q)
        for state in table.states():
            for action, q in table.row(state).items():
                assert math.isfinite(q) and action.atom.name in known
                entry = table.entry(state, action)
                assert entry is not None and entry.updates >= 0 and entry.shown >= 0


@pytest.mark.parametrize("value", [math.inf, -math.inf, math.nan])
@pytest.mark.parametrize("field", ["q", "initial_q"])
def test_a_policy_value_that_is_not_finite_is_refused_on_one_line(
    tmp_path: Path, policy_doc: dict[str, Any], value: float, field: str
) -> None:
    """The fuzz above seldom draws one (most of its edits are refused for other reasons), so
    each is also given here: JSON's Infinity and NaN load as floats."""
    doc = json.loads(json.dumps(policy_doc))
    if field == "q":
        doc["table"]["states"][0]["actions"][0]["q"] = value
    else:
        doc["table"]["initial_q"] = value
    path = tmp_path / "edited.json"
    path.write_text(json.dumps(doc))
    assert read_or_refuse(lambda p: load_policy(p, get_task("pickplace")), path) is None


@FUZZ
@given(data=st.binary(max_size=300) | st.text(max_size=300).map(str.encode))
def test_any_bytes_as_a_policy_are_refused_on_one_line(tmp_path: Path, data: bytes) -> None:
    path = tmp_path / "noise.json"
    path.write_bytes(data)
    assert read_or_refuse(lambda p: load_policy(p, get_task("pickplace")), path) is None


# -- vocabularies ---------------------------------------------------------------------------
default_lines = default_vocabulary_text().splitlines()
toml_values = st.sampled_from(
    [
        "nan",
        "inf",
        "-inf",
        "1e400",
        '"good"',
        "[]",
        "{}",
        "true",
        "10",
        "-50.5",
        '"move(up)"',
        '"x"',
        '"qualifier"',
        '"command"',
        '"control"',
        '"stop"',
        '"',
    ]
)


@FUZZ
@given(
    edits=st.lists(
        st.tuples(st.integers(0, len(default_lines) - 1), toml_values | st.text(max_size=8)),
        min_size=1,
        max_size=5,
    )
)
def test_an_edited_vocabulary_loads_or_is_refused_on_one_line(
    tmp_path: Path, edits: list[tuple[int, str]]
) -> None:
    lines = list(default_lines)
    for row, value in edits:
        key, sep, _ = lines[row].partition("=")
        lines[row] = f"{key}= {value}" if sep else value
    path = tmp_path / "edited.toml"
    path.write_text("\n".join(lines), encoding="utf-8", errors="surrogatepass")
    vocabulary = read_or_refuse(load_vocabulary, path)
    if vocabulary is not None:
        assert all(math.isfinite(m.reward) for m in vocabulary)


@FUZZ
@given(data=st.binary(max_size=300))
def test_any_bytes_as_a_vocabulary_are_refused_on_one_line(tmp_path: Path, data: bytes) -> None:
    path = tmp_path / "noise.toml"
    path.write_bytes(data)
    assert read_or_refuse(load_vocabulary, path) is None


def test_a_predicate_name_with_a_newline_is_refused_on_one_line(
    tmp_path: Path, policy_doc: dict[str, Any]
) -> None:
    """The fuzz above found it: the refusal echoes the file's predicate names, and a name
    edited to hold a newline split the message in two. It is shown escaped."""
    doc = json.loads(json.dumps(policy_doc))
    doc["predicates"][0] = "dist\nside"
    path = tmp_path / "edited.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(UserError, match=r"other predicates \(dist\\nside, ") as refused:
        load_policy(path, get_task("pickplace"))
    assert "\n" not in str(refused.value)
