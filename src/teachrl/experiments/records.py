"""The typed records of the paper's experiment: one repetition, its episodes, its snapshots.

A repetition's record is what :func:`teachrl.experiments.paper.run_repetition` returns and what
``reps/<condition>-<rep>.json`` holds (:meth:`RepetitionRecord.to_dict`, the same keys as
ever); :meth:`RepetitionRecord.from_dict` reads one back and checks every field, so that a file
edited by hand or cut short is named in one line instead of failing deep in the report.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from teachrl.session.loop import EpisodeReport


class RecordError(ValueError):
    """A repetition record whose content is not what the experiment writes."""


_REQUIRED = object()


def _get(
    data: Mapping[str, Any], name: str, kind: type | tuple[type, ...], default: Any = _REQUIRED
) -> Any:
    """``data[name]`` checked to be of ``kind``; ``default`` for a field older records lack."""
    if not isinstance(data, Mapping):
        raise RecordError(f"expected an object, found {type(data).__name__}")
    if name not in data:
        if default is not _REQUIRED:
            return default
        raise RecordError(f"field {name!r} is missing")
    value = data[name]
    if kind in (float, int) and isinstance(value, bool):
        raise RecordError(f"field {name!r} must be a number, not {value!r}")
    if kind is float and isinstance(value, int):
        value = float(value)
    if not isinstance(value, kind):
        names = kind.__name__ if isinstance(kind, type) else "/".join(k.__name__ for k in kind)
        raise RecordError(f"field {name!r} must be {names}, not {type(value).__name__}")
    if isinstance(value, float) and not math.isfinite(value):
        raise RecordError(f"field {name!r} must be finite, not {value}")
    return value


def _from(cls: type, data: Mapping[str, Any], optional: Mapping[str, Any] = {}) -> Any:
    """An instance of the plain dataclass ``cls`` from ``data``, every field checked;
    ``optional`` gives the defaults of fields that older records may lack."""
    types = {"float": float, "int": int, "bool": bool, "str": str}
    values = {}
    for f in dataclasses.fields(cls):
        kind = types.get(str(f.type))
        values[f.name] = _get(
            data, f.name, kind if kind is not None else dict, optional.get(f.name, _REQUIRED)
        )
    return cls(**values)


class _Plain:
    """A flat record: read back from its JSON object with every field checked, and written as
    one (the dataclass's fields are the JSON keys)."""

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Any:
        """Read back :meth:`to_dict` (checked)."""
        return _from(cls, data)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready."""
        return dataclasses.asdict(self)  # type: ignore[call-overload]


@dataclass(frozen=True)
class EpisodeRecord(_Plain):
    """One real episode of a repetition."""

    reward: float
    task_reward: float
    robot_time: float
    """Seconds on the robot clock, waits included."""
    waiting_time: float
    """The part of ``robot_time`` the robot stood still for its teacher."""
    wall_time: float
    steps: int
    success: bool
    outcome: str
    interventions: dict[str, int]
    """Feedback events by kind, and times asked."""

    @classmethod
    def of(cls, e: EpisodeReport) -> EpisodeRecord:
        """The record of a finished episode's report."""
        return cls(
            e.reward,
            e.task_reward,
            e.robot_time,
            e.waiting_time,
            e.wall_time,
            e.steps,
            e.success,
            e.outcome,
            dict(sorted(e.interventions.items())),
        )

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> EpisodeRecord:
        """Read back :meth:`to_dict` (checked)."""
        record: EpisodeRecord = _from(cls, data, {"waiting_time": 0.0})
        if not all(isinstance(v, int) for v in record.interventions.values()):
            raise RecordError("field 'interventions' must count events in whole numbers")
        return record


@dataclass(frozen=True)
class SnapshotRecord(_Plain):
    """One policy snapshot, scored greedily with no teacher on held-out tasks."""

    episode: int
    """Real episodes before it."""
    robot_time: float
    waiting_time: float
    success: float
    incomplete: float
    failed: float


@dataclass(frozen=True)
class TestRecord(_Plain):
    """The final policy's test on unseen tasks (:meth:`Evaluation.to_dict`)."""

    __test__ = False  # not a pytest class

    episodes: int
    success: float
    incomplete: float
    failed: float
    mean_steps: float
    mean_robot_time: float


@dataclass(frozen=True)
class RepetitionRecord:
    """One repetition: the learning run, its snapshots, its test, and what it cost here."""

    condition: str
    rep: int
    seed: int
    env: str
    episodes: list[EpisodeRecord]
    demonstrations: int
    demo_time: float
    simulation_time: float
    simulation_wall: float
    simulation_episodes: int
    snapshots: list[SnapshotRecord]
    rstates: int
    test: TestRecord
    learn_wall: float
    wall_time: float
    cpu_time: float
    code: dict[str, Any] = field(default_factory=dict)
    policy: dict[str, Any] = field(default_factory=dict)
    first_practice_time: float = 0.0
    """The part of ``simulation_time`` practised before the first real episode."""
    first_practice_wall: float = 0.0
    """The part of ``simulation_wall`` spent on it."""

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> RepetitionRecord:
        """Read back :meth:`to_dict`, checking every field.

        Raises:
            RecordError: naming the first field that is missing or of the wrong kind.
        """
        episodes = _get(data, "episodes", list)
        snapshots = _get(data, "snapshots", list)
        if not episodes or not snapshots:
            raise RecordError("a repetition needs its episodes and its snapshots")
        return cls(
            condition=_get(data, "condition", str),
            rep=_get(data, "rep", int),
            seed=_get(data, "seed", int),
            env=_get(data, "env", str),
            episodes=[EpisodeRecord.from_dict(e) for e in episodes],
            demonstrations=_get(data, "demonstrations", int),
            demo_time=_get(data, "demo_time", float),
            simulation_time=_get(data, "simulation_time", float),
            simulation_wall=_get(data, "simulation_wall", float),
            simulation_episodes=_get(data, "simulation_episodes", int),
            snapshots=[SnapshotRecord.from_dict(s) for s in snapshots],
            rstates=_get(data, "rstates", int),
            test=TestRecord.from_dict(_get(data, "test", dict)),
            learn_wall=_get(data, "learn_wall", float),
            wall_time=_get(data, "wall_time", float),
            cpu_time=_get(data, "cpu_time", float),
            code=dict(data.get("code") or {}),
            policy=dict(data.get("policy") or {}),
            # Records written before the first practice existed had none.
            first_practice_time=_get(data, "first_practice_time", float, 0.0),
            first_practice_wall=_get(data, "first_practice_wall", float, 0.0),
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: the keys of ``reps/*.json``."""
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        out["episodes"] = [e.to_dict() for e in self.episodes]
        out["snapshots"] = [s.to_dict() for s in self.snapshots]
        out["test"] = self.test.to_dict()
        return out
