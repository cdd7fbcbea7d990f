"""Demonstrations as data: local Minari datasets and motion-capture CSV files.

A *demonstration set* is a directory laid out as Minari lays out a local dataset
(``<path>/data/metadata.json`` and ``<path>/data/main_data.hdf5``), so Minari's own tools read it
(``MINARI_DATASETS_PATH=<parent of path> minari show <name of path>``). It is written through
Minari's path-based storage API (``MinariStorage.new(data_path, ...)``), never through the global
``~/.minari`` directory and never from the hub. Each episode holds:

- ``observations``: the task's observation vector of every frame (pick-and-place: the 10 numbers
  of :func:`~teachrl.tasks.pickplace.frame.observation_from_frame`), one more than actions;
- ``actions``: the primitive commands (pick-and-place: dx, dy, dz, grip);
- ``rewards``, ``terminations``, ``truncations``: R_task of each step, as the task computes it;
- ``infos/time``: the timestamp of every frame;
- the episode attribute ``teachrl_meta``: the trace's meta (strategy, success, source, ...) as JSON.

:func:`load_demonstrations` also reads a *motion-capture CSV* exported by a hand tracker
(Kinect-style): one row per frame with ``time`` (seconds), the hand ``hand_x, hand_y, hand_z``,
the object ``object_x, object_y, object_z``, the goal marker ``goal_x, goal_y, goal_z`` and an
optional ``grip`` (1: the hand is closed). Positions are metres **in the robot's frame** (x
forward, y left, z up; the same world frame as Fetch), the hand position being the grasp point;
convert tracker coordinates before importing. Lines starting with ``#`` are comments.

:class:`DemonstrationRecorder` wraps an environment so that stepping it records the
demonstration (recording is a side effect of stepping, as with Minari's ``DataCollector``, which
needs jax to buffer steps; this one does not).
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import re
import shutil
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from teachrl.core.demos import Trace
from teachrl.core.predicates import Frame
from teachrl.errors import UserError
from teachrl.storage.files import staging_path, sweep_staging

FORMAT_VERSION = 1
"""Version of teachrl's layout inside the Minari dataset (metadata key ``teachrl_format``)."""
DATA_DIR = "data"
"""Minari keeps a dataset's files in ``<dataset>/data``."""
META_ATTR = "teachrl_meta"
"""Episode attribute that holds the trace's meta as JSON."""


# --------------------------------------------------------------------------------------------
# Frame codecs: how each task's frames become observation vectors and back.


@dataclass(frozen=True)
class FrameCodec:
    """Turns a task's frames into fixed-size observation vectors and back, for storage."""

    size: int
    """Numbers per observation."""
    encode: Callable[[Frame], np.ndarray]
    """frame -> observation vector."""
    decode: Callable[[np.ndarray, float], Frame]
    """(observation vector, time) -> frame."""
    action_size: int
    """Numbers per primitive action."""


def frame_codec(task_name: str) -> FrameCodec:
    """The frame codec of ``task_name``: the task's own encoding of its frames."""
    from teachrl.tasks import get_task

    task = get_task(task_name)
    if not task.observation_size:
        raise UserError(f"no demonstration format for task {task_name!r}: it cannot store frames")
    return FrameCodec(task.observation_size, task.encode_frame, task.decode_frame, task.action_size)


# --------------------------------------------------------------------------------------------
# Minari datasets.


def _task_rewards(trace: Trace, task_name: str) -> tuple[list[float], list[bool]]:
    """R_task of every step of ``trace`` and whether it ended the episode."""
    from teachrl.tasks import get_task

    task = get_task(task_name)
    rewards, terminations = [], []
    for i in range(len(trace.actions)):
        reward, done = task.task_reward(trace.frames[i], trace.frames[i + 1])
        rewards.append(float(reward))
        terminations.append(bool(done))
    return rewards, terminations


def _dataset_id(path: Path) -> str:
    # Minari's ids are (namespace/)name(-vN); the directory's own name keeps the layout that
    # minari.load_dataset expects when MINARI_DATASETS_PATH is the parent directory.
    name = re.sub(r"[^-\w]", "_", path.name) or "demonstrations"
    return name


def save_demonstrations(
    path: str | Path,
    traces: Sequence[Trace],
    task_name: str,
    env_name: str = "kinematic",
    meta: dict[str, Any] | None = None,
    overwrite: bool = False,
) -> Path:
    """Write ``traces`` as a local Minari dataset in the directory ``path``.

    The dataset is built in a temporary directory beside ``path`` and renamed into place, so an
    interrupted save never leaves half a dataset.

    Args:
        path: the dataset directory (created; must not exist unless ``overwrite``).
        traces: the demonstrations.
        task_name: the task they demonstrate (``pickplace``); decides the observation layout.
        env_name: the environment they were recorded on (``kinematic``, ``fetch``, ``mocap``).
        meta: dataset-level information (author, seed, ...), stored as JSON.
        overwrite: replace an existing dataset at ``path``.

    Returns:
        The dataset directory.

    Raises:
        UserError: if ``path`` exists (and not ``overwrite``), there are no traces, or a trace
            does not fit the task's observation layout.
    """
    from minari import __version__ as minari_version
    from minari.data_collector.episode_buffer import EpisodeBuffer
    from minari.dataset.minari_storage import MinariStorage

    path = Path(path).absolute()  # Minari doubles a relative data path
    if not traces:
        raise UserError("no demonstrations to save")
    if path.exists() and not overwrite:
        raise UserError(f"{path} already exists; choose another directory or remove it")
    codec = frame_codec(task_name)
    buffers = []
    for n, trace in enumerate(traces):
        try:
            observations = np.stack([codec.encode(f) for f in trace.frames]).astype(np.float64)
            actions = np.stack([np.asarray(a, dtype=np.float64) for a in trace.actions])
        except (KeyError, ValueError, TypeError) as exc:
            raise UserError(
                f"demonstration {n}: frames do not fit task {task_name}: {exc}"
            ) from None
        if observations.shape[1] != codec.size or actions.shape[1:] != (codec.action_size,):
            raise UserError(f"demonstration {n}: wrong observation or action size")
        rewards, terminations = _task_rewards(trace, task_name)
        truncations = [False] * len(rewards)
        if not any(terminations):
            truncations[-1] = True  # the demonstrator stopped without reaching an end
        buffers.append(
            EpisodeBuffer(
                id=n,
                observations=observations,
                actions=actions,
                rewards=rewards,
                terminations=terminations,
                truncations=truncations,
                infos={"time": np.asarray(trace.times, dtype=np.float64)},
            )
        )
    # float64 spaces: the stored numbers are exactly the trace's, so loading restores it exactly.
    observation_space = gym.spaces.Box(-np.inf, np.inf, shape=(codec.size,), dtype=np.float64)
    action_space = gym.spaces.Box(-1.0, 1.0, shape=(codec.action_size,), dtype=np.float64)

    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        # What a killed save left beside its target (tens of MB each) goes before a new one.
        sweep_staging(path.parent)
        # Not mkdtemp: its directories are private (0700); mkdir lets the umask decide.
        staging = staging_path(path)
        staging.mkdir()
    except OSError as exc:
        raise UserError(f"{path}: cannot write the dataset ({exc.strerror or exc})") from None
    try:
        storage = MinariStorage.new(
            staging / DATA_DIR,
            observation_space=observation_space,
            action_space=action_space,
            data_format="hdf5",
        )
        storage.update_metadata(
            {
                "dataset_id": _dataset_id(path),
                "minari_version": minari_version,
                "description": f"teachrl demonstrations of {task_name} on {env_name}",
                "algorithm_name": "human or scripted demonstrations",
                "teachrl_format": FORMAT_VERSION,
                "teachrl_task": task_name,
                "teachrl_env": env_name,
                "teachrl_meta": json.dumps(meta or {}, default=str),
            }
        )
        storage.update_episodes(buffers)
        storage.update_episode_metadata(
            {META_ATTR: json.dumps(t.meta, default=str)} for t in traces
        )
        if path.exists():
            shutil.rmtree(path)
        os.replace(staging, path)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    return path


@dataclass
class DatasetInfo:
    """What a demonstration set says about itself."""

    path: Path
    task: str
    env: str
    episodes: int
    steps: int
    meta: dict[str, Any]


def _data_path(path: Path) -> Path:
    """The directory holding ``metadata.json``: ``path/data`` (Minari's layout) or ``path``."""
    for candidate in (path / DATA_DIR, path):
        if (candidate / "metadata.json").is_file():
            return candidate
    raise UserError(f"{path} is not a demonstration dataset (no {DATA_DIR}/metadata.json)")


def _open_dataset(path: Path) -> tuple[Any, dict[str, Any]]:
    from minari import MinariDataset

    from teachrl.storage.files import read_json

    data_path = _data_path(path)
    # Minari reads metadata.json itself and fails on a hand-edited one with whatever error the
    # first bad key gives; reading it first turns every such file into one line.
    raw = read_json(data_path / "metadata.json", "demonstration dataset")
    if not isinstance(raw, dict):
        raise UserError(f"{path}: corrupt demonstration dataset (metadata.json is not an object)")
    for key in ("total_episodes", "total_steps"):
        value = raw.get(key)
        if not isinstance(value, int) or isinstance(value, bool) or value < 0:
            raise UserError(
                f"{path}: corrupt demonstration dataset ({key} is {value!r}, not a count)"
            )
    try:
        dataset = MinariDataset(data_path)
        metadata = dict(dataset.storage.metadata)
    except Exception as exc:
        raise UserError(
            f"{path}: not a readable Minari dataset ({type(exc).__name__}: {exc})".splitlines()[0]
        ) from None
    version = metadata.get("teachrl_format", FORMAT_VERSION)
    if not isinstance(version, int) or isinstance(version, bool) or version < 1:
        raise UserError(f"{path}: corrupt demonstration dataset (format version {version!r})")
    if version > FORMAT_VERSION:
        raise UserError(
            f"{path}: demonstration format {version} is newer than this teachrl reads "
            f"({FORMAT_VERSION}); upgrade teachrl"
        )
    return dataset, metadata


def _dataset_meta(path: Path, raw: Any, what: str) -> dict[str, Any]:
    """The JSON object a dataset keeps as text (its own meta, an episode's meta)."""
    from teachrl.storage.files import parse_json

    text = raw.decode("utf-8", "replace") if isinstance(raw, bytes) else str(raw)
    meta = parse_json(text, f"{path}: {what}", "demonstration dataset")
    if not isinstance(meta, dict):
        raise UserError(f"{path}: corrupt demonstration dataset ({what} is not an object)")
    return meta


def dataset_info(path: str | Path) -> DatasetInfo:
    """The task, environment, size and meta of a saved demonstration set."""
    path = Path(path).absolute()  # Minari doubles a relative data path
    dataset, metadata = _open_dataset(path)
    return DatasetInfo(
        path,
        str(metadata.get("teachrl_task", "pickplace")),
        str(metadata.get("teachrl_env", "unknown")),
        int(dataset.total_episodes),
        int(dataset.total_steps),
        _dataset_meta(path, metadata.get("teachrl_meta", "{}"), "teachrl_meta"),
    )


def check_episode(
    where: str, observations: np.ndarray, actions: np.ndarray, times: np.ndarray, codec: FrameCodec
) -> None:
    """The rules every stored demonstration obeys, as the CSV reader applies them: one more
    observation than actions, the task's widths, as many times as observations, finite numbers
    and time that advances.

    Raises:
        UserError: naming the episode and the broken rule.
    """
    problem = None
    if observations.ndim != 2 or observations.shape[1] != codec.size:
        problem = f"observations of shape {observations.shape}, not (n, {codec.size})"
    elif actions.ndim != 2 or actions.shape[1] != codec.action_size:
        problem = f"actions of shape {actions.shape}, not (n, {codec.action_size})"
    elif len(observations) != len(actions) + 1 or len(actions) == 0:
        problem = f"{len(observations)} observations for {len(actions)} actions"
    elif times.shape != (len(observations),):
        problem = f"{times.size} times for {len(observations)} observations"
    elif not (np.isfinite(observations).all() and np.isfinite(actions).all()):
        problem = "observations or actions that are not finite numbers"
    elif not np.isfinite(times).all() or (np.diff(times) <= 0).any():
        problem = "times that are not finite or do not advance"
    if problem is not None:
        raise UserError(f"{where}: corrupt demonstration ({problem})")


def _load_dataset(path: Path) -> list[Trace]:
    dataset, metadata = _open_dataset(path)
    _dataset_meta(path, metadata.get("teachrl_meta", "{}"), "teachrl_meta")  # whole, or refused
    task_name = str(metadata.get("teachrl_task", "pickplace"))
    codec = frame_codec(task_name)
    n = int(dataset.total_episodes)
    try:
        episode_meta = list(dataset.storage.get_episode_metadata(range(n)))
        episodes = list(dataset.storage.get_episodes(range(n)))
    except Exception as exc:
        message = f"{path}: corrupt demonstration dataset ({type(exc).__name__}: {exc})"
        raise UserError(message.splitlines()[0]) from None
    if len(episodes) != n or len(episode_meta) != n:
        raise UserError(f"{path}: corrupt demonstration dataset (fewer episodes than {n})")
    traces = []
    for number, (episode, attrs) in enumerate(zip(episodes, episode_meta, strict=True)):
        where = f"{path} episode {number}"
        try:
            observations = np.asarray(episode["observations"], dtype=np.float64)
            actions = np.asarray(episode["actions"], dtype=np.float64)
            infos = episode.get("infos") or {}
            times = (
                np.asarray(infos["time"], dtype=np.float64)
                if "time" in infos
                else np.arange(len(observations), dtype=np.float64)
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise UserError(f"{where}: corrupt demonstration ({exc})") from None
        check_episode(where, observations, actions, times, codec)
        time_list = [float(t) for t in times]
        frames = [codec.decode(obs, t) for obs, t in zip(observations, time_list, strict=True)]
        meta = _dataset_meta(path, attrs.get(META_ATTR, "{}"), f"episode {number} meta")
        traces.append(Trace(frames, [a.copy() for a in actions], time_list, meta))
    return traces


def load_demonstrations(path: str | Path) -> list[Trace]:
    """The demonstrations in ``path``: a dataset directory or a motion-capture CSV file.

    Raises:
        UserError: when the path does not exist, is not a dataset, or is a bad CSV (the message
            names the file and the line).
    """
    path = Path(path).absolute()  # Minari doubles a relative data path
    if path.is_dir():
        return _load_dataset(path)
    if not path.exists():
        raise UserError(f"{path}: no such file or directory")
    return [load_mocap_csv(path)]


# --------------------------------------------------------------------------------------------
# Motion-capture CSV.

POSITION_COLUMNS = tuple(f"{part}_{axis}" for part in ("hand", "object", "goal") for axis in "xyz")
REQUIRED_COLUMNS = ("time", *POSITION_COLUMNS)
MIN_FRAMES = 3
"""Fewer frames than this is no demonstration (and most likely a truncated export)."""
MOTION_SCALE = 0.05
"""A command's dx = hand displacement / 0.05 m (one Fetch step), clipped to [-1, 1]."""
FINGERS_OPEN = 0.1
FINGERS_HOLDING = 0.05
FINGERS_CLOSED = 0.0
"""Synthesized finger openings (m): open, closed on the object, closed on nothing."""
NEAR = 0.03
"""Per-axis hand-object distance (m) within which a closed hand holds the object."""
MOVED = 0.01
"""The object counts as displaced when it is this far (m) from where it rested."""
STILL = 0.002
"""Tracker noise (m): an object this close to where it rests has not moved."""


def _read_rows(path: Path) -> tuple[list[str], list[tuple[int, list[str]]]]:
    """The header and the data rows of a CSV with their line numbers (comments skipped)."""
    name = path.name
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise UserError(f"{name}: cannot read ({exc.strerror or exc})") from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise UserError(f"{name}: not a CSV file (not UTF-8 text)") from None
    if "\x00" in text:
        raise UserError(f"{name}: not a CSV file (binary data)")
    lines = [
        (number, line)
        for number, line in enumerate(text.splitlines(), start=1)
        if line.strip() and not line.lstrip().startswith("#")
    ]
    if not lines:
        raise UserError(f"{name}: empty file (expected a header line and frames)")
    rows = [
        (number, [cell.strip() for cell in next(csv.reader(io.StringIO(line)))])
        for number, line in lines
    ]
    header_line, header = rows[0]
    missing = [c for c in REQUIRED_COLUMNS if c not in header]
    if missing:
        raise UserError(
            f"{name} line {header_line}: missing column(s) {', '.join(missing)} "
            f"(need {', '.join(REQUIRED_COLUMNS)}, optional grip)"
        )
    return header, rows[1:]


def _parse_table(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Times, positions (n x 9: hand, object, goal) and the grip column (or None) of a CSV."""
    name = path.name
    header, rows = _read_rows(path)
    index = {c: header.index(c) for c in header}
    has_grip = "grip" in index
    if len(rows) < MIN_FRAMES:
        raise UserError(
            f"{name}: only {len(rows)} frame(s); a demonstration needs at least {MIN_FRAMES}"
        )
    times, positions, grips = [], [], []
    for number, cells in rows:
        if len(cells) != len(header):
            raise UserError(f"{name} line {number}: {len(cells)} values for {len(header)} columns")

        def number_of(column: str, number: int = number, cells: list[str] = cells) -> float:
            text = cells[index[column]]
            try:
                value = float(text)
            except ValueError:
                raise UserError(
                    f"{name} line {number}: {column} is not a number ({text!r})"
                ) from None
            if not math.isfinite(value):
                raise UserError(f"{name} line {number}: {column} is {text} (a number is needed)")
            return value

        t = number_of("time")
        if times and t <= times[-1]:
            what = "goes backwards" if t < times[-1] else "does not advance"
            raise UserError(f"{name} line {number}: time {what} ({t:.2f} after {times[-1]:.2f})")
        times.append(t)
        positions.append([number_of(c) for c in POSITION_COLUMNS])
        if has_grip:
            g = number_of("grip")
            if g not in (0.0, 1.0):
                raise UserError(
                    f"{name} line {number}: grip must be 0 or 1, not {cells[index['grip']]!r}"
                )
            grips.append(g == 1.0)
    return (
        np.asarray(times),
        np.asarray(positions),
        np.asarray(grips, dtype=bool) if has_grip else None,
    )


def infer_grip(hand: np.ndarray, obj: np.ndarray) -> np.ndarray:
    """When the hand is closed, for a file without a ``grip`` column.

    The hand holds the object while the object, near the hand, is away from where it rested
    before and after the carry; it closes one frame before the object starts moving (the grasp)
    and opens one frame after it settles (the release). An object that never moves was never
    grasped.
    """
    n = len(hand)
    closed = np.zeros(n, dtype=bool)
    start, end = obj[0], obj[-1]
    if np.linalg.norm(end - start) < 2 * MOVED:
        return closed
    near = np.all(np.abs(obj - hand) < NEAR, axis=1)
    away = (np.linalg.norm(obj - start, axis=1) > MOVED) & (
        np.linalg.norm(obj - end, axis=1) > MOVED
    )
    carry = np.flatnonzero(near & away)
    if carry.size == 0:
        return closed
    first, last = int(carry[0]), int(carry[-1])
    # Walk back over the frames where the object was already leaving its rest, then one more:
    # the frame where the hand closed on the resting object. Likewise after the carry.
    while first > 0 and near[first - 1] and np.linalg.norm(obj[first - 1] - start) > STILL:
        first -= 1
    if first > 0 and near[first - 1]:
        first -= 1
    while last < n - 1 and near[last + 1] and np.linalg.norm(obj[last + 1] - end) > STILL:
        last += 1
    closed[first : last + 1] = True
    return closed


def mocap_trace(
    times: np.ndarray,
    hand: np.ndarray,
    obj: np.ndarray,
    goal: np.ndarray,
    grip: np.ndarray | None = None,
    meta: dict[str, Any] | None = None,
) -> Trace:
    """A pick-and-place trace from tracked hand, object and goal positions (robot frame, m).

    The command of frame i is the hand's displacement to frame i+1 divided by 0.05 m (clipped to
    [-1, 1]) and the gripper state of frame i+1 (closed: -1, open: +1), so a closing hand reads
    as ``grasp`` and an opening one as ``release``. The finger opening of each frame is
    synthesized (open 0.1 m, holding 0.05 m, closed on nothing 0) so the gripper predicates hold
    as on the robot.
    """
    from teachrl.tasks.pickplace import predicates as P

    closed = infer_grip(hand, obj) if grip is None else np.asarray(grip, dtype=bool)
    near = np.all(np.abs(obj - hand) < NEAR, axis=1)
    fingers = np.where(closed, np.where(near, FINGERS_HOLDING, FINGERS_CLOSED), FINGERS_OPEN)
    frames: list[Frame] = [
        {
            "gripper": hand[i].copy(),
            "object": obj[i].copy(),
            "goal": goal[i].copy(),
            "fingers": float(fingers[i]),
            "time": float(times[i]),
        }
        for i in range(len(times))
    ]
    actions = []
    for i in range(len(times) - 1):
        command = np.empty(4)
        command[:3] = np.clip((hand[i + 1] - hand[i]) / MOTION_SCALE, -1.0, 1.0)
        command[3] = -1.0 if closed[i + 1] else 1.0
        actions.append(command)
    success = any(P.delivered(f) for f in frames)
    info = {"strategy": "human", "success": bool(success), "source": "mocap"}
    info.update(meta or {})
    return Trace(frames, actions, [float(t) for t in times], info)


def load_mocap_csv(path: str | Path) -> Trace:
    """One demonstration from a motion-capture CSV (see the module docstring for the columns).

    Raises:
        UserError: naming the file and the line, for missing columns, values that are not
            finite numbers, time that does not advance, too few frames, or a file that is not
            a readable CSV.
    """
    path = Path(path).absolute()  # Minari doubles a relative data path
    times, positions, grip = _parse_table(path)
    return mocap_trace(
        times,
        positions[:, 0:3],
        positions[:, 3:6],
        positions[:, 6:9],
        grip,
        meta={"file": path.name, "grip": "recorded" if grip is not None else "inferred"},
    )


# --------------------------------------------------------------------------------------------
# Recording while stepping.


class DemonstrationRecorder(gym.Wrapper[np.ndarray, np.ndarray, np.ndarray, np.ndarray]):
    """Records every episode stepped through it as a :class:`Trace` (recording by stepping).

    Wrap the environment a person (or the scripted demonstrator) drives; each ``reset`` starts a
    trace and each ``step`` appends its frame, command and time (``info["robot_time"]``, else the
    step count times the control period). :meth:`save` writes the finished traces.
    """

    def __init__(
        self,
        env: gym.Env[np.ndarray, np.ndarray],
        task_name: str = "pickplace",
        period: float = 0.04,
    ) -> None:
        super().__init__(env)
        self._codec = frame_codec(task_name)
        self.task_name = task_name
        self.period = period
        self.traces: list[Trace] = []
        self._frames: list[Frame] = []
        self._actions: list[np.ndarray] = []
        self._times: list[float] = []

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        self._finish(success=False)
        obs, info = self.env.reset(seed=seed, options=options)
        self._frames = [self._codec.decode(np.asarray(obs), 0.0)]
        self._times = [0.0]
        return obs, info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        t = float(info.get("robot_time", len(self._frames) * self.period))
        self._frames.append(self._codec.decode(np.asarray(obs), t))
        self._actions.append(np.asarray(action, dtype=np.float64).copy())
        self._times.append(t)
        if terminated or truncated:
            self._finish(success=bool(info.get("is_success", terminated)))
        return obs, float(reward), terminated, truncated, info

    def _finish(self, success: bool) -> None:
        if self._actions:
            self.traces.append(
                Trace(self._frames, self._actions, self._times, {"success": success})
            )
        self._frames, self._actions, self._times = [], [], []

    def save(self, path: str | Path, env_name: str = "kinematic", **kwargs: Any) -> Path:
        """Write the recorded traces (an episode in progress is kept, as truncated)."""
        self._finish(success=False)
        return save_demonstrations(path, self.traces, self.task_name, env_name, **kwargs)


def traces_equal(a: Iterable[Trace], b: Iterable[Trace]) -> bool:
    """Whether two lists of traces hold exactly the same frames, actions, times and meta."""
    a, b = list(a), list(b)
    if len(a) != len(b):
        return False
    for x, y in zip(a, b, strict=True):
        if x.times != y.times or x.meta != y.meta or len(x.actions) != len(y.actions):
            return False
        if any(not np.array_equal(p, q) for p, q in zip(x.actions, y.actions, strict=True)):
            return False
        for f, g in zip(x.frames, y.frames, strict=True):
            if set(f) != set(g):
                return False
            if any(not np.array_equal(np.asarray(f[k]), np.asarray(g[k])) for k in f):
                return False
    return True
