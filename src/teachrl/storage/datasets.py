"""Demonstrations as data: local Minari datasets and motion-capture CSV files.

A *demonstration set* is a directory laid out as Minari lays out a local dataset
(``<path>/data/metadata.json`` and ``<path>/data/main_data.hdf5``), so Minari's own tools read it
(``minari.MinariDataset("<path>/data")``; and ``MINARI_DATASETS_PATH=<parent of path> minari show
<name of path>`` when the directory is named as Minari names datasets, ``NAME-vN``, e.g.
``demos make --out demos-v0``). It is written through
Minari's path-based storage API (``MinariStorage.new(data_path, ...)``), never through the global
``~/.minari`` directory and never from the hub. Each episode holds:

- ``observations``: the task's observation vector of every frame (pick-and-place: the 10 numbers
  of :func:`~teachrl.tasks.pickplace.frame.observation_from_frame`), one more than actions;
- ``actions``: the primitive commands (pick-and-place: dx, dy, dz, grip);
- ``rewards``, ``terminations``, ``truncations``: R_task of each step, as the task computes it;
- ``infos/time``: the timestamp of every frame;
- the episode attribute ``teachrl_meta``: the trace's meta (strategy, success, source, ...) as JSON.

:func:`load_demonstrations` also reads a *motion-capture CSV* exported by a tracker: one row per
frame with ``time`` (seconds), three columns for each point the task tracks and the task's
optional 0/1 columns (pick-and-place, :mod:`teachrl.tasks.pickplace.mocap`: the hand
``hand_x, hand_y, hand_z``, the object ``object_x, ...``, the goal marker ``goal_x, ...`` and an
optional ``grip``, 1 when the hand is closed). Positions are metres **in the robot's frame** (x
forward, y left, z up; the same world frame as Fetch); convert tracker coordinates before
importing. Lines starting with ``#`` are comments. This module reads and checks the file; the
task (``Task.from_mocap``) turns its columns into frames and commands.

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
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from teachrl.core.demonstrations import Trace, TrackedMotion, step_reward
from teachrl.core.predicates import Frame
from teachrl.errors import UserError, one_line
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
    from teachrl.tasks.base import STORE_FRAMES

    task = get_task(task_name)
    if not task.observation_size:
        raise UserError(
            f"no demonstration format for task {task_name!r}: it cannot store frames; "
            f"{STORE_FRAMES}"
        )
    return FrameCodec(task.observation_size, task.encode_frame, task.decode_frame, task.action_size)


# --------------------------------------------------------------------------------------------
# Minari datasets.


def _task_rewards(trace: Trace, task_name: str) -> tuple[list[float], list[bool]]:
    """R_task of every step of ``trace`` and whether it ended the episode."""
    from teachrl.tasks import get_task

    task = get_task(task_name)
    rewards, terminations = [], []
    for i in range(len(trace.actions)):
        reward, done = step_reward(task, trace.frames[i], trace.frames[i + 1])
        rewards.append(reward)
        terminations.append(done)
    return rewards, terminations


def _dataset_id(path: Path) -> str:
    """The Minari id of a dataset at ``path``: its directory's name, versioned.

    >>> _dataset_id(Path("runs/demos")), _dataset_id(Path("pushes-v2"))
    ('demos-v0', 'pushes-v2')
    """
    # Minari's ids are (namespace/)name-vN: without the version, Minari's own spec of the
    # dataset fails. A directory named so (demos-v0) is also what `minari show` finds when
    # MINARI_DATASETS_PATH is its parent.
    name = re.sub(r"[^-\w]", "_", path.name) or "demonstrations"
    return name if re.search(r"-v\d+$", name) else f"{name}-v0"


def save_demonstrations(
    path: str | Path,
    traces: Sequence[Trace],
    task_name: str,
    env_name: str | None = None,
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
        env_name: the environment they were recorded on (``kinematic``, ``fetch``, ``mocap``);
            None: not known (it was recorded as ``kinematic``, whatever the task).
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
            actions = np.stack(
                [np.atleast_1d(np.asarray(a, dtype=np.float64)) for a in trace.actions]
            )
        except (KeyError, ValueError, TypeError) as exc:
            raise UserError(
                f"demonstration {n}: frames do not fit task {task_name}: {exc}"
            ) from None
        if observations.shape[1] != codec.size:
            raise UserError(
                f"demonstration {n}: its frames encode to {observations.shape[1]} numbers, "
                f"where task {task_name}'s observation_size is {codec.size}"
            )
        if actions.shape[1:] != (codec.action_size,):
            raise UserError(
                f"demonstration {n}: its actions have shape {actions.shape[1:]}, where task "
                f"{task_name}'s action_size is {codec.action_size}: give each step's primitive "
                "as an array"
            )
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
    # [-1, 1] per dimension (the shipped tasks' primitives), widened to hold every action
    # stored: a task whose primitives go further (the README's corridor, to 2) is still
    # described truly, so a reader's action_space.contains() holds for its own data.
    stacked = np.concatenate([b.actions for b in buffers])
    action_space = gym.spaces.Box(
        np.minimum(-1.0, stacked.min(axis=0)),
        np.maximum(1.0, stacked.max(axis=0)),
        dtype=np.float64,
    )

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
            env_spec=_env_spec(task_name, env_name),
            data_format="hdf5",
        )
        storage.update_metadata(
            {
                "dataset_id": _dataset_id(path),
                "minari_version": minari_version,
                "description": (
                    f"teachrl demonstrations of {task_name} on "
                    f"{env_name or 'an unnamed environment'}"
                ),
                "algorithm_name": "human or scripted demonstrations",
                "teachrl_format": FORMAT_VERSION,
                "teachrl_task": task_name,
                "teachrl_env": env_name or "unknown",  # as it reads back a dataset without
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
    task: str | None
    """Its task; None for a dataset teachrl did not write (no ``teachrl_task``), which is read
    as the task it is given for."""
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
            f"{path}: not a readable Minari dataset ({type(exc).__name__}: {one_line(exc)})"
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
        _stored_task(metadata),
        str(metadata.get("teachrl_env", "unknown")),
        int(dataset.total_episodes),
        int(dataset.total_steps),
        _dataset_meta(path, metadata.get("teachrl_meta", "{}"), "teachrl_meta"),
    )


def _stored_task(metadata: dict[str, Any]) -> str | None:
    """The task a dataset names (None: not written by teachrl)."""
    task = metadata.get("teachrl_task")
    return None if task is None else str(task)


def check_demonstrated_task(path: str | Path, wanted: str) -> None:
    """Refuse, before any work starts (and before a session is recorded), a dataset directory
    of another task than ``wanted`` (a CSV is read as any task's), or a path that cannot hold
    demonstrations: nothing there, or a JSON file.

    Raises:
        UserError: naming the dataset's task, or the path, and what to do.
    """
    if Path(path).is_dir():
        stored = dataset_info(path).task
        if stored is not None:  # another library's dataset is read as the task it is given for
            _same_task(Path(path).absolute(), stored, wanted)
    else:
        _demonstrations_file(Path(path).absolute())


def _demonstrations_file(path: Path) -> None:
    """Refuse what cannot be a motion-capture file: nothing there, or a JSON file."""
    if not path.exists():
        raise UserError(f"{path}: no such file or directory")
    if path.suffix.lower() == ".json":  # most likely a policy given for demonstrations
        raise UserError(
            f"{path} is a JSON file, not demonstrations: give a dataset directory (teachrl "
            "demos make/record) or a motion-capture CSV (a policy is given with --policy)"
        )


def _same_task(path: Path, stored: str, wanted: str | None) -> None:
    if wanted is not None and wanted != stored:
        raise UserError(
            f"{path} holds {stored} demonstrations, not {wanted}: "
            f"use --task {stored}, or give {wanted} demonstrations"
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


def _load_dataset(path: Path, wanted: str | None = None) -> list[Trace]:
    dataset, metadata = _open_dataset(path)
    _dataset_meta(path, metadata.get("teachrl_meta", "{}"), "teachrl_meta")  # whole, or refused
    stored = _stored_task(metadata)
    if stored is not None:
        _same_task(path, stored, wanted)
    task_name = stored or wanted or "pickplace"
    codec = frame_codec(task_name)
    period: float | None = None  # a step's robot seconds, for a dataset that keeps no times
    n = int(dataset.total_episodes)
    try:
        episode_meta = list(dataset.storage.get_episode_metadata(range(n)))
        episodes = list(dataset.storage.get_episodes(range(n)))
    except Exception as exc:
        raise UserError(
            f"{path}: corrupt demonstration dataset ({type(exc).__name__}: {one_line(exc)})"
        ) from None
    if len(episodes) != n or len(episode_meta) != n:
        raise UserError(f"{path}: corrupt demonstration dataset (fewer episodes than {n})")
    traces = []
    for number, (episode, attrs) in enumerate(zip(episodes, episode_meta, strict=True)):
        where = f"{path} episode {number}"
        try:
            observations = np.asarray(episode["observations"], dtype=np.float64)
            actions = np.asarray(episode["actions"], dtype=np.float64)
            infos = episode.get("infos") or {}
            if "time" in infos:
                times = np.asarray(infos["time"], dtype=np.float64)
            else:  # another library's: one control period of the task's robot a step
                period = period or task_step_seconds(task_name)
                times = period * np.arange(len(observations), dtype=np.float64)
        except (KeyError, TypeError, ValueError) as exc:
            raise UserError(f"{where}: corrupt demonstration ({exc})") from None
        check_episode(where, observations, actions, times, codec)
        time_list = [float(t) for t in times]
        frames = [codec.decode(obs, t) for obs, t in zip(observations, time_list, strict=True)]
        meta = _dataset_meta(path, attrs.get(META_ATTR, "{}"), f"episode {number} meta")
        if "time" not in infos:
            meta.setdefault("times", "one control period a step (the dataset keeps none)")
        if "success" not in meta:  # another library's: the env's own word, where it kept it,
            meta["success"] = _foreign_success(episode, infos)  # else its reward at the end
        traces.append(Trace(frames, [a.copy() for a in actions], time_list, meta))
    return traces


def _env_spec(task_name: str, env_name: str | None) -> Any:
    """The gymnasium spec of a shipped task's environment (None for a user's task or env)."""
    from teachrl.tasks import GYM_IDS

    gym_id = GYM_IDS.get((task_name, env_name or ""))
    return None if gym_id is None else gym.spec(gym_id)


def _foreign_success(episode: Any, infos: Any) -> bool:
    """Whether an episode of a dataset teachrl did not write succeeded: its last
    ``is_success`` (or ``success``) info, else whether it terminated on a positive reward (a
    task's reward for reaching its goal; failures and steps cost)."""
    for key in ("is_success", "success"):
        if key in infos and np.atleast_1d(infos[key]).size:
            return bool(np.atleast_1d(infos[key])[-1])
    terminations = np.atleast_1d(episode.get("terminations", []))
    rewards = np.atleast_1d(episode.get("rewards", []))
    return bool(terminations.size and terminations[-1] and rewards.size and rewards[-1] > 0)


def task_step_seconds(task_name: str) -> float:
    """Robot seconds of one step of ``task_name``'s default environment (its control period),
    which times a dataset that kept no times of its own."""
    from teachrl.tasks import get_task, make_env
    from teachrl.tasks.base import env_control_period

    task = get_task(task_name)
    env = make_env(task, task.default_env)
    try:
        return env_control_period(env)
    finally:
        env.close()


def load_demonstrations(path: str | Path, task_name: str | None = None) -> list[Trace]:
    """The demonstrations in ``path``: a dataset directory or a motion-capture CSV file (of
    ``task_name``, by default pickplace). A dataset names its own task; given ``task_name``,
    one of another task is refused. A dataset another library wrote (Minari's own, with no
    ``teachrl_task``) is read as ``task_name``'s; without ``infos["time"]`` its steps are one
    control period of the task's robot each, and its success is its last ``is_success`` info
    (else: it terminated on a positive reward).

    Raises:
        UserError: when the path does not exist, is not a dataset, holds another task's
            demonstrations, or is a bad CSV (the message names the file and the line).
    """
    path = Path(path).absolute()  # Minari doubles a relative data path
    if path.is_dir():
        return _load_dataset(path, task_name)
    _demonstrations_file(path)
    return [load_mocap_csv(path, task_name or "pickplace")]


# --------------------------------------------------------------------------------------------
# Motion-capture CSV: read here, turned into the task's frames by the task (``Task.from_mocap``).

MIN_FRAMES = 3
"""Fewer frames than this is no demonstration (and most likely a truncated export)."""


def _point_columns(points: tuple[str, ...]) -> tuple[str, ...]:
    return tuple(f"{point}_{axis}" for point in points for axis in "xyz")


def _mocap_task(task_name: str) -> Any:
    """The task, refused in one line when it has no motion-capture format."""
    from teachrl.tasks import get_task

    task = get_task(task_name)
    if not task.mocap_points:
        raise UserError(
            f"task {task_name!r} has no motion-capture format, so a file is no demonstrations "
            "of it: give the directory teachrl demos make or demos record wrote"
        )
    return task


def mocap_columns(task_name: str) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """The required and the optional columns of ``task_name``'s motion-capture CSV."""
    task = _mocap_task(task_name)
    return ("time", *_point_columns(tuple(task.mocap_points))), tuple(task.mocap_flags)


def _optional(columns: tuple[str, ...]) -> str:
    return f", optional {', '.join(columns)}" if columns else ""


def _read_rows(
    path: Path, required: tuple[str, ...], optional: tuple[str, ...]
) -> tuple[list[str], list[tuple[int, list[str]]]]:
    """The header and the data rows of a CSV with their line numbers (comments skipped)."""
    name = str(path)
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
    missing = [c for c in required if c not in header]
    if missing:
        raise UserError(
            f"{name} line {header_line}: missing column(s) {', '.join(missing)} "
            f"(need {', '.join(required)}{_optional(optional)})"
        )
    return header, rows[1:]


def _parse_table(path: Path, points: tuple[str, ...], flags: tuple[str, ...]) -> TrackedMotion:
    """The times, tracked points and 0/1 flag columns of a motion-capture CSV."""
    name = path.name
    position_columns = _point_columns(points)
    header, rows = _read_rows(path, ("time", *position_columns), flags)
    index = {c: header.index(c) for c in header}
    present = [flag for flag in flags if flag in index]
    if len(rows) < MIN_FRAMES:
        raise UserError(
            f"{name}: only {len(rows)} frame(s); a demonstration needs at least {MIN_FRAMES}"
        )
    times: list[float] = []
    positions: list[list[float]] = []
    values: dict[str, list[bool]] = {flag: [] for flag in present}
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
        positions.append([number_of(c) for c in position_columns])
        for flag in present:
            value = number_of(flag)
            if value not in (0.0, 1.0):
                raise UserError(
                    f"{name} line {number}: {flag} must be 0 or 1, not {cells[index[flag]]!r}"
                )
            values[flag].append(value == 1.0)
    table = np.asarray(positions)
    return TrackedMotion(
        np.asarray(times),
        {point: table[:, 3 * k : 3 * k + 3] for k, point in enumerate(points)},
        {flag: np.asarray(v, dtype=bool) for flag, v in values.items()},
    )


def load_mocap_csv(path: str | Path, task_name: str = "pickplace") -> Trace:
    """One demonstration of ``task_name`` from a motion-capture CSV: a ``time`` column, three
    columns per tracked point of the task (pick-and-place: ``hand_x`` ... ``goal_z``) and its
    optional 0/1 columns (``grip``); the task turns them into frames.

    Raises:
        UserError: naming the file and the line, for missing columns, values that are not
            finite numbers, time that does not advance, too few frames, or a file that is not
            a readable CSV; or naming a task without a motion-capture format.
    """
    task = _mocap_task(task_name)
    path = Path(path).absolute()  # Minari doubles a relative data path
    _demonstrations_file(path)  # a policy given by mistake is said so, as --demos-from says
    motion = _parse_table(path, tuple(task.mocap_points), tuple(task.mocap_flags))
    return task.from_mocap(replace(motion, meta={"file": path.name}))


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
        # An action index (a Discrete space) is kept as a 1-array, as the datasets store it.
        self._actions.append(np.atleast_1d(np.asarray(action, dtype=np.float64)).copy())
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

    def save(self, path: str | Path, env_name: str | None = None, **kwargs: Any) -> Path:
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
