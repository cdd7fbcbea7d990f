"""Tests of demonstrations as data: Minari round trips and motion-capture CSV import."""

from __future__ import annotations

import json
from importlib import resources
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

from teachrl.core.demonstrations import Trace, tried_episodes
from teachrl.errors import UserError
from teachrl.storage.datasets import (
    DemonstrationRecorder,
    dataset_info,
    load_demonstrations,
    load_mocap_csv,
    save_demonstrations,
    traces_equal,
)
from teachrl.tasks import get_task, make_env
from teachrl.tasks.pickplace.expert import demonstrate
from teachrl.tasks.pickplace.mocap import infer_grip

EXAMPLE = Path(str(resources.files("teachrl") / "data" / "example_mocap.csv"))
HEADER = "time,hand_x,hand_y,hand_z,object_x,object_y,object_z,goal_x,goal_y,goal_z,grip"


@pytest.fixture(scope="module")
def task():
    return get_task("pickplace")


@pytest.fixture(scope="module")
def traces(task):
    env = make_env(task, "kinematic")
    try:
        return demonstrate(env, 3, np.random.default_rng(7))
    finally:
        env.close()


def test_minari_round_trip_restores_traces_exactly(tmp_path, traces):
    path = save_demonstrations(
        tmp_path / "demos", traces, "pickplace", "kinematic", meta={"seed": 7}
    )
    loaded = load_demonstrations(path)
    assert traces_equal(loaded, traces)
    assert [t.meta["strategy"] for t in loaded] == [t.meta["strategy"] for t in traces]
    info = dataset_info(path)
    assert (info.task, info.env, info.episodes) == ("pickplace", "kinematic", 3)
    assert info.steps == sum(len(t) for t in traces)
    assert info.meta == {"seed": 7}


def test_a_dataset_of_an_unnamed_environment_does_not_claim_one(tmp_path, traces):
    path = save_demonstrations(tmp_path / "d", traces, "pickplace")  # it said kinematic
    assert dataset_info(path).env == "unknown"


def test_round_trip_detects_a_changed_number(tmp_path, traces):
    # The equality helper must be able to fail, or the round-trip test proves nothing.
    loaded = load_demonstrations(save_demonstrations(tmp_path / "d", traces, "pickplace"))
    loaded[1].frames[3]["gripper"][0] += 1e-12
    assert not traces_equal(loaded, traces)


def test_dataset_is_a_minari_dataset_with_rewards_and_times(tmp_path, traces, task):
    import minari

    path = save_demonstrations(tmp_path / "demos", traces, "pickplace")
    dataset = minari.MinariDataset(path / "data")
    assert dataset.spec.dataset_id == "demos-v0"  # Minari's own spec parses its id
    episode = next(dataset.iterate_episodes())
    assert episode.observations.shape == (len(traces[0].frames), 10)
    assert episode.actions.shape == (len(traces[0]), 4)
    assert list(episode.infos["time"]) == traces[0].times
    expected = [
        task.task_reward(a, b)[0]
        for a, b in zip(traces[0].frames, traces[0].frames[1:], strict=False)
    ]
    assert list(episode.rewards) == expected
    assert bool(episode.terminations[-1]) == traces[0].meta["success"]


def test_minari_finds_it_through_its_datasets_path(tmp_path, traces, monkeypatch):
    import minari

    save_demonstrations(tmp_path / "my-demos", traces, "pickplace")
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path))
    assert minari.load_dataset("my-demos").total_episodes == 3


def test_save_refuses_to_overwrite_and_leaves_no_staging(tmp_path, traces):
    path = save_demonstrations(tmp_path / "demos", traces, "pickplace")
    with pytest.raises(UserError, match="already exists"):
        save_demonstrations(path, traces, "pickplace")
    save_demonstrations(path, traces[:1], "pickplace", overwrite=True)
    assert len(load_demonstrations(path)) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["demos"]


def test_recorder_records_while_stepping(tmp_path, task):
    env = DemonstrationRecorder(make_env(task, "kinematic"))
    traces = demonstrate(env, 2, np.random.default_rng(3))
    assert env.traces  # every attempt, kept or not, was stepped and so recorded
    for trace in traces:
        # The env is stepped with float32 commands: the recorder keeps what the env received.
        assert any(
            r.times == trace.times
            and all(
                np.allclose(a, b, atol=1e-6) for a, b in zip(r.actions, trace.actions, strict=False)
            )
            and all(
                np.array_equal(f["object"], g["object"])
                for f, g in zip(r.frames, trace.frames, strict=False)
            )
            for r in env.traces
        )
    path = env.save(tmp_path / "rec")
    assert len(load_demonstrations(path)) == len(env.traces)


def test_not_a_dataset_is_refused(tmp_path):
    (tmp_path / "empty").mkdir()
    with pytest.raises(UserError, match="not a demonstration dataset"):
        load_demonstrations(tmp_path / "empty")
    with pytest.raises(UserError, match="no such file"):
        load_demonstrations(tmp_path / "missing.csv")


def test_an_unreadable_data_file_is_refused_in_one_whole_line(tmp_path, traces):
    """h5py's message runs over several lines: all of it is kept, on one line, its bracket
    closed (before, the message was cut after its first line, mid-bracket)."""
    path = save_demonstrations(tmp_path / "demos", traces, "pickplace", "kinematic")
    data = next(path.rglob("main_data.hdf5"))
    data.unlink()
    data.mkdir()  # a directory where the data file should be
    with pytest.raises(UserError, match=r"corrupt demonstration dataset|not a readable") as refused:
        load_demonstrations(path)
    message = str(refused.value)
    assert "\n" not in message and message.endswith(")"), message
    assert message.count("(") == message.count(")"), message


# --- motion capture ----------------------------------------------------------------------------


def test_example_csv_seeds_a_learner_with_a_successful_episode(task):
    traces = load_demonstrations(EXAMPLE)
    assert len(traces) == 1
    trace = traces[0]
    assert 60 <= len(trace.frames) <= 150
    assert trace.meta["success"] and trace.meta["source"] == "mocap"
    (episode,) = tried_episodes(traces, task)
    assert episode
    last = episode[-1]
    assert last.terminal and last.reward > 50
    steps = [task.task_reward(a, b) for a, b in zip(trace.frames, trace.frames[1:], strict=False)]
    first_end = next(r for r, done in steps if done)
    assert first_end == 100.0  # the demonstration ends by delivering, not by a drop
    assert any(t.raction.name == "grasp" for t in episode)


def test_example_csv_dataset_round_trip(tmp_path):
    trace = load_mocap_csv(EXAMPLE)
    path = save_demonstrations(tmp_path / "m", [trace], "pickplace", env_name="mocap")
    assert traces_equal(load_demonstrations(path), [trace])


def test_grip_is_inferred_when_the_column_is_missing(tmp_path, task):
    lines = EXAMPLE.read_text().splitlines()
    data = [line for line in lines if line and not line.startswith("#")]
    stripped = tmp_path / "nogrip.csv"
    stripped.write_text("\n".join(",".join(row.split(",")[:-1]) for row in data) + "\n")
    trace = load_mocap_csv(stripped)
    recorded = load_mocap_csv(EXAMPLE)
    assert trace.meta["grip"] == "inferred" and recorded.meta["grip"] == "recorded"
    closed = [f["fingers"] < 0.07 for f in trace.frames]
    truth = [f["fingers"] < 0.07 for f in recorded.frames]
    # Inferred from the object's motion: closed over most of the recorded carry, never elsewhere
    # far from it.
    overlap = sum(a and b for a, b in zip(closed, truth, strict=True))
    assert overlap >= 0.75 * sum(truth)
    assert sum(closed) <= sum(truth) + 4
    (episode,) = tried_episodes([trace], task)
    assert episode[-1].terminal and episode[-1].reward > 50


def test_an_object_that_never_moves_was_never_grasped():
    hand = np.linspace([1.3, 0.7, 0.5], [1.3, 0.7, 0.43], 20)
    obj = np.tile([1.3, 0.7, 0.425], (20, 1))
    assert not infer_grip(hand, obj).any()


def test_actions_are_hand_displacements_over_five_centimetres(tmp_path):
    path = tmp_path / "two.csv"
    path.write_text(
        HEADER
        + "\n0.0,1.30,0.70,0.50,1.2,0.6,0.425,1.4,0.8,0.425,0"
        + "\n0.1,1.31,0.70,0.40,1.2,0.6,0.425,1.4,0.8,0.425,0"
        + "\n0.2,1.31,0.70,0.40,1.2,0.6,0.425,1.4,0.8,0.425,1\n"
    )
    trace = load_mocap_csv(path)
    np.testing.assert_allclose(trace.actions[0], [0.2, 0.0, -1.0, 1.0])  # dz clipped at -1
    assert trace.actions[1][3] == -1.0  # the hand closes: a grasp command
    assert trace.frames[2]["fingers"] == 0.0  # closed far from the object: on nothing
    assert trace.times == [0.0, 0.1, 0.2]


def _csv(tmp_path: Path, body: str, name: str = "demo.csv") -> Path:
    rows = [
        "0.00,1.30,0.70,0.50,1.2,0.6,0.425,1.4,0.8,0.425,0",
        "0.03,1.30,0.70,0.49,1.2,0.6,0.425,1.4,0.8,0.425,0",
        "0.07,1.30,0.70,0.48,1.2,0.6,0.425,1.4,0.8,0.425,0",
    ]
    path = tmp_path / name
    path.write_text(body.format(header=HEADER, rows="\n".join(rows)))
    return path


@pytest.mark.parametrize(
    ("body", "message"),
    [
        (
            "time,hand_x,hand_y,hand_z,object_x,object_y,object_z\n0,1,1,1,1,1,1\n",
            r"demo\.csv line 1: missing column\(s\) goal_x, goal_y, goal_z",
        ),
        (
            "# exported by tracker\n{header}\n{rows}\n"
            "0.10,1.30,nan,0.48,1.2,0.6,0.425,1.4,0.8,0.4,0\n",
            r"demo\.csv line 6: hand_y is nan",
        ),
        (
            "{header}\n{rows}\n0.10,1.30,0.70,0.48,1.2,abc,0.425,1.4,0.8,0.4,0\n",
            r"demo\.csv line 5: object_y is not a number \('abc'\)",
        ),
        (
            "{header}\n{rows}\n0.43,1.3,0.7,0.48,1.2,0.6,0.425,1.4,0.8,0.4,0\n"
            "0.40,1.3,0.7,0.48,1.2,0.6,0.425,1.4,0.8,0.4,0\n",
            r"demo\.csv line 6: time goes backwards \(0\.40 after 0\.43\)",
        ),
        (
            "{header}\n{rows}\n0.07,1.3,0.7,0.48,1.2,0.6,0.425,1.4,0.8,0.4,0\n",
            r"demo\.csv line 5: time does not advance",
        ),
        (
            "{header}\n0.0,1.3,0.7,0.48,1.2,0.6,0.425,1.4,0.8,0.4,0\n",
            r"demo\.csv: only 1 frame\(s\)",
        ),
        (
            "{header}\n{rows}\n0.10,1.3,0.7,0.48,1.2,0.6,0.425,1.4,0.8\n",
            r"demo\.csv line 5: 9 values for 11 columns",
        ),
        (
            "{header}\n{rows}\n0.10,1.3,0.7,0.48,1.2,0.6,0.425,1.4,0.8,0.4,2\n",
            r"demo\.csv line 5: grip must be 0 or 1",
        ),
        ("", r"demo\.csv: empty file"),
        ("just some words\nand more words\n", r"demo\.csv line 1: missing column"),
    ],
    ids=[
        "missing-columns",
        "nan",
        "not-a-number",
        "time-backwards",
        "time-stuck",
        "too-few-rows",
        "short-row",
        "bad-grip",
        "empty",
        "prose",
    ],
)
def test_bad_csv_is_refused_naming_file_and_line(tmp_path, body, message):
    path = _csv(tmp_path, body)
    with pytest.raises(UserError, match=message) as info:
        load_demonstrations(path)
    assert "\n" not in str(info.value)


def test_binary_file_is_not_a_csv(tmp_path):
    path = tmp_path / "demo.csv"
    path.write_bytes(bytes(range(256)) * 4)
    with pytest.raises(UserError, match=r"demo\.csv: not a CSV file"):
        load_demonstrations(path)


def test_unreadable_file_is_refused(tmp_path, monkeypatch):
    path = _csv(tmp_path, "{header}\n{rows}\n")

    def denied(self: Path) -> bytes:
        raise PermissionError(13, "Permission denied")

    # chmod 0 does not stop root, so the refusal is simulated where the file is read.
    monkeypatch.setattr(Path, "read_bytes", denied)
    with pytest.raises(UserError, match=r"demo\.csv: cannot read \(Permission denied\)"):
        load_demonstrations(path)


def test_saving_frames_of_another_shape_is_refused(tmp_path):
    bad = Trace([{"gripper": np.zeros(2)}, {"gripper": np.zeros(2)}], [np.zeros(4)], [0.0, 1.0])
    with pytest.raises(UserError, match="demonstration 0"):
        save_demonstrations(tmp_path / "x", [bad], "pickplace")
    with pytest.raises(UserError, match="no demonstrations"):
        save_demonstrations(tmp_path / "y", [], "pickplace")


def test_trace_meta_survives_as_json(tmp_path, traces):
    traces = [
        Trace(t.frames, t.actions, t.times, {**t.meta, "notes": {"k": [1, 2]}}) for t in traces
    ]
    loaded = load_demonstrations(save_demonstrations(tmp_path / "d", traces, "pickplace"))
    assert loaded[0].meta["notes"] == {"k": [1, 2]}
    assert json.dumps(loaded[0].meta)


def test_a_relative_dataset_path_works(tmp_path, monkeypatch):
    """`teachrl demos make --out demos/` is how people call it: a path relative to the cwd."""
    import numpy as np

    from teachrl.tasks import get_task, make_env
    from teachrl.tasks.pickplace.expert import demonstrate

    monkeypatch.chdir(tmp_path)
    traces = demonstrate(make_env(get_task("pickplace"), "kinematic"), 2, np.random.default_rng(0))
    save_demonstrations("demos", traces, "pickplace")
    assert len(load_demonstrations("demos")) == 2


def test_a_task_without_a_motion_capture_format_is_refused_on_one_line():
    with pytest.raises(UserError, match=r"navigation.*no motion-capture format"):
        load_mocap_csv(EXAMPLE, "navigation")


def test_a_dataset_another_library_wrote_is_read_as_the_task_it_is_given_for(
    tmp_path, task, monkeypatch
):
    """Minari's own ``create_dataset_from_buffers`` on the registered env, with no teachrl keys
    and no times: the steps are the robot's control period (not one second each, which put
    these demonstrations at 25 times their motion), success is the episode's end, and it is
    read as the task it is given for (not assumed to be pick-and-place's, nor refused)."""
    import gymnasium as gym
    import minari
    from minari.data_collector import EpisodeBuffer

    import teachrl.tasks  # noqa: F401  (registers the env ids)
    from teachrl.storage.datasets import check_demonstrated_task

    env = gym.make("teachrl/PickPlaceKinematic-v0")
    rng = np.random.default_rng(0)
    buffers = []
    for seed in (500, 501):
        obs, _ = env.reset(seed=seed)
        steps: dict[str, list] = {"observations": [obs], "actions": [], "rewards": []}
        steps |= {"terminations": [], "truncations": []}
        while True:
            frame = task.frame(obs, 0.0)
            action = task.instantiate(task.expert(frame), frame, rng).astype(np.float32)
            obs, reward, terminated, truncated, _ = env.step(action)
            for key, value in zip(
                ("observations", "actions", "rewards", "terminations", "truncations"),
                (obs, action, reward, terminated, truncated),
                strict=True,
            ):
                steps[key].append(value)
            if terminated or truncated:
                break
        buffers.append(EpisodeBuffer(**{k: np.array(v) for k, v in steps.items()}))
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path))
    dataset = minari.create_dataset_from_buffers(
        "foreign-v0",
        buffers,
        env=env,
        eval_env=env.spec,
        algorithm_name="expert",
        author="a lab",
        author_email="lab@example.org",
        description="a lab's own demonstrations",
        data_format="hdf5",
    )
    path = Path(dataset.spec.data_path).parent
    assert dataset_info(path).task is None
    check_demonstrated_task(path, "pickplace")  # not refused
    traces = load_demonstrations(path, "pickplace")
    assert [len(t) for t in traces] == [len(b.actions) for b in buffers]
    assert all(np.allclose(np.diff(t.times), 0.04) for t in traces)
    assert all(t.meta["success"] for t in traces)  # each ended at the goal, +100
    assert "control period" in traces[0].meta["times"]
    env.close()


def test_the_declared_action_space_holds_every_stored_action(tmp_path, traces):
    """A task whose primitives go past [-1, 1] (the README's corridor moves up to 2) is saved
    with an action space that holds its actions, so Minari's readers can trust it."""
    import minari

    wide = [Trace(t.frames, [a * 1.75 for a in t.actions], t.times, t.meta) for t in traces]
    path = save_demonstrations(tmp_path / "wide", wide, "pickplace", "kinematic")
    dataset = minari.load_dataset(str(path.absolute()))
    assert (
        dataset.action_space.high.max()
        >= 1.75 * max(abs(a).max() for t in traces for a in t.actions) - 1e-9
    )
    assert all(
        dataset.action_space.contains(a) for e in dataset.iterate_episodes() for a in e.actions
    )
    assert traces_equal(load_demonstrations(path), wide)
    # It names the shipped env, so Minari can make it again.
    assert dataset.recover_environment().spec.id == "teachrl/PickPlaceKinematic-v0"


# --- added by the mutation audit --------------------------------------------------------------


def test_a_demonstration_that_reached_no_end_is_stored_as_truncated(
    tmp_path: Path, traces: list[Trace]
) -> None:
    """A person who stopped before the end: Minari sees a truncated last step."""
    import minari

    cut = Trace(traces[0].frames[:6], traces[0].actions[:5], traces[0].times[:6])
    path = save_demonstrations(tmp_path / "cut", [cut], "pickplace")
    episode = next(minari.MinariDataset(path / "data").iterate_episodes())
    assert not episode.terminations.any()
    assert list(episode.truncations) == [False] * 4 + [True]


@pytest.mark.parametrize(
    ("key", "value", "message"),
    [
        ("teachrl_format", 0, "format version 0"),
        ("total_episodes", True, "total_episodes is True"),
    ],
)
def test_a_metadata_number_out_of_its_range_is_refused(
    tmp_path: Path, traces: list[Trace], key: str, value: object, message: str
) -> None:
    """Format version 0 and a count that is a JSON boolean are corrupt, not read."""
    path = save_demonstrations(tmp_path / "d", traces[:1], "pickplace")
    meta_path = path / "data" / "metadata.json"
    meta = json.loads(meta_path.read_text())
    meta[key] = value
    meta_path.write_text(json.dumps(meta))
    with pytest.raises(UserError, match=message):
        load_demonstrations(path)


def test_an_episode_without_actions_or_with_a_stuck_clock_is_corrupt() -> None:
    """``check_episode`` refuses one observation and no action, and two frames at one time."""
    from teachrl.storage.datasets import check_episode, frame_codec

    codec = frame_codec("pickplace")
    obs = np.zeros((1, codec.size))
    with pytest.raises(UserError, match="1 observations for 0 actions"):
        check_episode("e", obs, np.zeros((0, codec.action_size)), np.zeros(1), codec)
    obs, actions = np.zeros((3, codec.size)), np.zeros((2, codec.action_size))
    with pytest.raises(UserError, match="do not advance"):
        check_episode("e", obs, actions, np.array([0.0, 0.1, 0.1]), codec)


def test_a_foreign_episodes_success_is_its_last_word_or_a_positive_final_reward() -> None:
    """The last ``is_success`` info counts, not the first; without one, success is a
    termination on a positive reward (not a zero one, nor a positive reward that did not end
    the episode)."""
    from teachrl.storage.datasets import _foreign_success

    assert _foreign_success({}, {"is_success": [False, True]})
    end = {"terminations": [False, True], "rewards": [-1.0, 100.0]}
    assert _foreign_success(end, {})
    assert not _foreign_success({**end, "rewards": [-1.0, 0.0]}, {})
    assert not _foreign_success({**end, "terminations": [False, False]}, {})


class EndsUnsuccessful(gym.Wrapper[Any, Any, Any, Any]):
    """Reports no robot time, and ends the episode on its second step as a failure."""

    def reset(self, **kwargs: Any) -> Any:
        self.steps = 0
        return self.env.reset(**kwargs)

    def step(self, action: Any) -> Any:
        obs, reward, _, _, info = self.env.step(action)
        self.steps += 1
        info = {k: v for k, v in info.items() if k != "robot_time"} | {"is_success": False}
        return obs, reward, self.steps == 2, False, info


def test_the_recorder_times_steps_by_its_period_and_keeps_the_envs_word_on_success(
    tmp_path: Path, task: Any
) -> None:
    """Without ``robot_time`` a step is one period after the last; an episode that terminated
    unsuccessfully is recorded as failed; one in progress is saved too."""
    env = DemonstrationRecorder(EndsUnsuccessful(make_env(task, "kinematic")), period=0.1)
    env.reset(seed=0)
    still = np.zeros(4, dtype=np.float32)
    env.step(still)
    env.step(still)
    assert env.traces[0].times == pytest.approx([0.0, 0.1, 0.2])
    assert env.traces[0].meta["success"] is False
    env.reset(seed=1)
    env.step(still)  # in progress when saved
    assert len(load_demonstrations(env.save(tmp_path / "rec"))) == 2


def test_traces_equal_compares_meta_and_the_frames_keys(traces: list[Trace]) -> None:
    """A changed meta, or a frame with a key more, makes two traces differ."""
    t = traces[0]
    other = Trace(t.frames, t.actions, t.times, {**t.meta, "note": "x"})
    assert not traces_equal([t], [other])
    frames = [dict(f) for f in t.frames]
    frames[0]["extra"] = 1.0
    assert not traces_equal([t], [Trace(frames, t.actions, t.times, t.meta)])


def test_a_csv_of_two_frames_is_refused_and_an_indented_comment_is_a_comment(
    tmp_path: Path,
) -> None:
    """Fewer than three frames is no demonstration; ``  # ...`` is a comment, not a row."""
    path = _csv(tmp_path, "{header}\n  # the hand was occluded here\n{rows}\n")
    assert len(load_mocap_csv(path).frames) == 3
    rows = [line for line in path.read_text().splitlines() if not line.lstrip().startswith("#")]
    short = tmp_path / "two.csv"
    short.write_text("\n".join(rows[:3]) + "\n")  # the header and two frames
    with pytest.raises(UserError, match=r"only 2 frame\(s\)"):
        load_mocap_csv(short)
