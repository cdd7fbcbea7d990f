"""Tests of the Fetch adapter: it must look and act like the kinematic simulator.

Frame layout and finger sum on known Fetch observations, the work volume under random actions,
Gymnasium's contract, the MuJoCo version guard, the grasp, the expert on fixed seeds, videos, and
a short learning run on Fetch (slow).
"""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("gymnasium_robotics")

from gymnasium.utils.env_checker import check_env

from teachrl.errors import UserError
from teachrl.session.video import VideoRecorder
from teachrl.tasks.base import env_control_period
from teachrl.tasks.pickplace import predicates as P
from teachrl.tasks.pickplace.expert import expert_action
from teachrl.tasks.pickplace.fetch import (
    PickPlaceObservation,
    PrimitiveExecutor,
    check_mujoco_version,
    make_fetch_env,
)
from teachrl.tasks.pickplace.frame import (
    GRIPPER_HOME,
    TABLE_HEIGHT,
    frame_from_observation,
)
from teachrl.tasks.pickplace.video import draw_frame

warnings.filterwarnings("ignore", module="gymnasium")


@pytest.fixture(scope="module")
def env() -> gym.Env[np.ndarray, np.ndarray]:
    """One adapter for the module (building Fetch takes a while)."""
    e = make_fetch_env()
    yield e
    e.close()


def run_expert(env: gym.Env[np.ndarray, np.ndarray], seed: int) -> tuple[bool, int, float]:
    """One expert episode: (success, primitives, robot seconds)."""
    rng = np.random.default_rng(seed)
    obs, info = env.reset(seed=seed)
    steps = 0
    while True:
        frame = frame_from_observation(obs)
        command = P.instantiate(expert_action(frame), frame, rng)
        obs, _, terminated, truncated, info = env.step(command.astype(np.float32))
        steps += 1
        if terminated or truncated:
            return bool(info["is_success"]), steps, float(info["robot_time"])


def test_observation_layout_on_a_known_fetch_observation() -> None:
    fetch_obs = {
        "observation": np.arange(25, dtype=float) / 100.0,
        "achieved_goal": np.array([0.03, 0.04, 0.05]),
        "desired_goal": np.array([1.3, 0.8, 0.6]),
    }
    wrapper = PickPlaceObservation.__new__(PickPlaceObservation)
    obs = wrapper.observation(fetch_obs)
    assert obs.shape == (10,)
    np.testing.assert_allclose(obs[0:3], [0.00, 0.01, 0.02])  # gripper
    np.testing.assert_allclose(obs[3:6], [0.03, 0.04, 0.05])  # block
    np.testing.assert_allclose(obs[6:9], [1.3, 0.8, 0.6])  # goal
    assert obs[9] == pytest.approx(0.1)  # 0.09 + 0.10, kept inside the observation space
    fetch_obs["observation"][9:11] = [0.024, 0.025]
    assert wrapper.observation(fetch_obs)[9] == pytest.approx(0.049)


def test_reset_matches_the_kinematic_start(env: gym.Env[np.ndarray, np.ndarray]) -> None:
    obs, info = env.reset(seed=3)
    frame = frame_from_observation(obs)
    assert np.all(np.abs(frame["gripper"] - GRIPPER_HOME) < 0.05 + 0.003)
    assert P.gripper_open(frame) and not P.is_holding(frame)
    assert frame["object"][2] == pytest.approx(TABLE_HEIGHT, abs=1e-3)
    assert info == {
        "is_success": False,
        "out_of_bounds": False,
        "robot_time": 0.0,
        "control_steps": 0,
        "dropped": False,
    }
    starts = [env.reset(seed=s)[0][0:3] for s in range(4)]
    assert np.ptp(np.array(starts), axis=0).max() > 0.01  # the start really is random


def test_frame_constants_match_fetch(env: gym.Env[np.ndarray, np.ndarray]) -> None:
    base = env.unwrapped
    np.testing.assert_allclose(base.initial_gripper_xpos, GRIPPER_HOME, atol=2e-5)
    assert base.height_offset == pytest.approx(TABLE_HEIGHT, abs=5e-4)


def test_control_period_is_read_from_fetch(env: gym.Env[np.ndarray, np.ndarray]) -> None:
    assert env.get_wrapper_attr("control_period") == pytest.approx(0.04)
    assert env_control_period(env) == pytest.approx(0.04)
    assert env.get_wrapper_attr("max_episode_steps") == 100


def test_a_move_lands_where_commanded(env: gym.Env[np.ndarray, np.ndarray]) -> None:
    obs, _ = env.reset(seed=5, options={"gripper": GRIPPER_HOME})
    for axis, sign in ((0, 1.0), (1, -1.0), (2, 1.0)):
        command = np.array([0.0, 0.0, 0.0, 1.0], dtype=np.float32)
        command[axis] = sign
        before = obs[0:3].copy()
        obs, reward, _, _, info = env.step(command)
        moved = obs[0:3] - before
        assert moved[axis] == pytest.approx(sign * P.ACTION_SCALE, abs=0.004)
        assert np.abs(np.delete(moved, axis)).max() < 0.004
        assert reward == -1.0 and info["control_steps"] >= 1


def test_grasp_holds_in_the_next_frame(env: gym.Env[np.ndarray, np.ndarray]) -> None:
    block = np.array([1.30, 0.75, TABLE_HEIGHT])
    offset = np.array([0.012, -0.015, 0.015])  # within GRASP_TOLERANCE on every axis
    obs, _ = env.reset(seed=0, options={"object": block, "gripper": block + offset + [0, 0, 0.1]})
    obs, *_ = env.step(np.array([0, 0, -1, 1], dtype=np.float32))
    obs, *_ = env.step(np.array([0, 0, -1, 1], dtype=np.float32))
    frame = frame_from_observation(obs)
    assert np.all(np.abs(frame["gripper"] - frame["object"]) < P.GRASP_TOLERANCE)
    obs, _, _, _, info = env.step(np.array([0, 0, 0, -1], dtype=np.float32))
    frame = frame_from_observation(obs)
    assert P.is_holding(frame), frame
    assert info["control_steps"] > 1 and info["robot_time"] > 3 * 0.04
    np.testing.assert_allclose(frame["gripper"], frame["object"], atol=0.01)  # centred
    obs, *_ = env.step(np.array([0, 0, 1, -1], dtype=np.float32))  # lift: the block comes along
    frame = frame_from_observation(obs)
    assert P.is_holding(frame) and frame["object"][2] > TABLE_HEIGHT + 0.04


def test_releasing_away_from_the_goal_is_a_drop(env: gym.Env[np.ndarray, np.ndarray]) -> None:
    block = np.array([1.30, 0.75, TABLE_HEIGHT])
    goal = np.array([1.45, 0.60, TABLE_HEIGHT])
    env.reset(seed=0, options={"object": block, "goal": goal, "gripper": block})
    obs, *_ = env.step(np.array([0, 0, 0, -1], dtype=np.float32))
    assert P.is_holding(frame_from_observation(obs))
    obs, *_ = env.step(np.array([0, 0, 1, -1], dtype=np.float32))
    obs, reward, terminated, _, info = env.step(np.array([0, 0, 0, 1], dtype=np.float32))
    assert info["dropped"] and terminated and reward == -10.0


def test_random_actions_never_leave_the_work_volume(env: gym.Env[np.ndarray, np.ndarray]) -> None:
    rng = np.random.default_rng(0)
    refused = 0
    for episode in range(4):
        obs, _ = env.reset(seed=episode)
        for _ in range(100):
            # Large moves, mostly in one direction per episode, to press against the walls.
            drift = np.zeros(4)
            drift[episode % 3] = 1.0 if episode % 2 else -1.0
            action = np.clip(rng.uniform(-1, 1, 4) + drift, -1, 1).astype(np.float32)
            before = obs[0:3].copy()
            obs, reward, terminated, truncated, info = env.step(action)
            g = obs[0:3]
            assert np.all(g >= P.WORKSPACE_LOW - 1e-6) and np.all(g <= P.WORKSPACE_HIGH + 1e-6)
            if info["out_of_bounds"]:
                refused += 1
                assert reward == -10.0 or info["dropped"] or info["is_success"]
                assert np.abs(g - before).max() < 0.01  # refused: (next to) no motion
            if terminated or truncated:
                obs, _ = env.reset()
    assert refused > 10  # the walls were really hit


def test_gymnasium_contract() -> None:
    e = make_fetch_env(max_episode_steps=20)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        check_env(e, skip_render_check=True)
    e.close()


def test_registered_gymnasium_id() -> None:
    import teachrl.tasks  # noqa: F401  (registers the ids)

    e = gym.make("teachrl/PickPlaceFetch-v0", max_episode_steps=7)
    obs, _ = e.reset(seed=0)
    assert obs.shape == (10,)
    for _ in range(7):
        *_, truncated, _ = e.step(np.array([0, 0, 0, 1], dtype=np.float32))
    assert truncated
    e.close()


def test_truncates_after_max_episode_steps() -> None:
    e = make_fetch_env(max_episode_steps=3)
    e.reset(seed=0)
    flags = [e.step(np.array([0, 0, 0, 1], dtype=np.float32))[3] for _ in range(3)]
    assert flags == [False, False, True]
    e.close()


@pytest.mark.parametrize("version", ["3.12.0", "3.13.1", "4.0.0", "3.12.0rc1"])
def test_mujoco_guard_refuses_new_mujoco(version: str) -> None:
    with pytest.raises(UserError, match=r"mujoco<3\.12"):
        check_mujoco_version(version)


@pytest.mark.parametrize("version", ["3.2.0", "3.11.0", "3.11.9.dev1"])
def test_mujoco_guard_accepts_pinned_mujoco(version: str) -> None:
    check_mujoco_version(version)


def test_mujoco_guard_runs_when_the_adapter_is_built(monkeypatch: pytest.MonkeyPatch) -> None:
    import mujoco

    monkeypatch.setattr(mujoco, "__version__", "3.12.0")
    with pytest.raises(UserError, match=r"gymnasium-robotics 1\.4\.2"):
        make_fetch_env()


def test_missing_extra_is_one_line(monkeypatch: pytest.MonkeyPatch) -> None:
    import sys

    monkeypatch.setitem(sys.modules, "gymnasium_robotics", None)
    with pytest.raises(UserError, match=r"teachrl\[robotics\]"):
        make_fetch_env()


@pytest.mark.parametrize("seed", [0, 1, 2, 3, 4, 5])
def test_expert_succeeds_on_fetch(env: gym.Env[np.ndarray, np.ndarray], seed: int) -> None:
    success, steps, robot_time = run_expert(env, seed)
    assert success
    assert robot_time >= steps * 0.04 - 1e-9  # every control period is counted


def test_executor_rejects_negative_start_noise() -> None:
    e = make_fetch_env()
    with pytest.raises(ValueError):
        PrimitiveExecutor(e.unwrapped, start_noise=-1)  # type: ignore[arg-type]
    e.close()


def test_drawing_and_gif(tmp_path: pytest.TempPathFactory) -> None:
    frame = {
        "gripper": GRIPPER_HOME,
        "object": np.array([1.2, 0.6, TABLE_HEIGHT]),
        "goal": np.array([1.5, 0.9, 0.7]),
        "fingers": 0.1,
    }
    image = draw_frame(frame, size=120)
    assert image.shape == (120, 240, 3) and image.dtype == np.uint8
    assert (image == [200, 30, 30]).all(axis=2).any()  # the block is drawn
    assert (image == [40, 170, 60]).all(axis=2).any()  # the goal is drawn
    path = tmp_path / "episode.gif"  # type: ignore[operator]
    with VideoRecorder(path, fps=10) as recorder:
        recorder.add(image)
        recorder.add(draw_frame({**frame, "gripper": frame["object"]}, size=120))
        recorder.pause(2)
    assert path.stat().st_size > 100
    with pytest.raises(UserError, match="mp4"):
        VideoRecorder(tmp_path / "episode.avi")  # type: ignore[operator]


@pytest.mark.slow
def test_fetch_video_and_short_learning_run(tmp_path: pytest.TempPathFactory) -> None:
    """A short hd-rl run on Fetch learns a policy that succeeds on Fetch; its video renders."""
    from teachrl.session.evaluation import EvaluateConfig, evaluate
    from teachrl.session.training import LearnConfig, learn
    from teachrl.session.video import record_evaluation

    result = learn(LearnConfig(env="fetch", condition="hd-rl", demos=10, episodes=40, seed=1))
    assert result.episodes and all(r.steps >= 1 for r in result.episodes)
    scores = evaluate(
        result.learner.table, result.task, EvaluateConfig(env="fetch", episodes=20, seed=1001)
    )
    assert scores.success >= 0.6, scores.to_dict()
    path = tmp_path / "fetch.mp4"  # type: ignore[operator]
    video = record_evaluation(
        result.learner.table,
        result.task,
        EvaluateConfig(env="fetch", episodes=1, seed=7, env_options={"width": 160, "height": 120}),
        path,
        episodes=1,
    )
    assert video.episodes == 1 and path.stat().st_size > 1000


def test_views_between_sub_steps_leave_the_physics_as_it_was() -> None:
    from teachrl.tasks.pickplace.fetch import VIEWS_PER_CONTROL

    def run(watch: bool) -> tuple[np.ndarray, int, int]:
        e = make_fetch_env()
        e.reset(seed=5)
        seen: list[float] = []
        if watch:
            base = e.unwrapped
            e.set_wrapper_attr("on_view", lambda: seen.append(float(base.data.time)))  # type: ignore[attr-defined]
        controls = 0
        for i in range(5):
            grip = -1.0 if i >= 3 else 1.0
            obs, *_, info = e.step(np.array([0.5, 0.3, -0.2, grip], dtype=np.float32))
            controls += int(info["control_steps"])
        e.close()
        assert seen == sorted(seen) and len(set(seen)) == len(seen)  # each view a new moment
        return obs, len(seen), controls

    plain, _, _ = run(False)
    watched, views, controls = run(True)
    np.testing.assert_array_equal(plain, watched)  # the same sub-steps, only sliced
    assert views == VIEWS_PER_CONTROL * controls


def test_live_view_renders_in_another_thread_what_fetch_renders() -> None:
    import threading

    from teachrl.tasks import get_task, make_env

    task = get_task("pickplace")
    try:
        options = task.video_options("fetch")
    except UserError as exc:
        pytest.skip(str(exc))
    e = make_env(task, "fetch", **options, width=160, height=120)
    e.reset(seed=3)
    for _ in range(2):
        e.step(np.array([0.6, -0.4, 0.2, 1.0], dtype=np.float32))
    view = task.live_view(e, 120)
    captured: list[object] = []
    view.on_motion(captured.append)
    state = view.capture({})
    e.step(np.array([-0.6, 0.4, 0.0, -1.0], dtype=np.float32))  # moves on after the capture
    assert len(captured) >= 4  # the motion within the primitive, seen between sub-steps
    pictures: list[np.ndarray] = []

    def render() -> None:
        pictures.append(view.render(state))
        view.close()

    thread = threading.Thread(target=render)
    thread.start()
    thread.join(60)
    e.close()
    assert pictures and pictures[0].shape == (120, 160, 3)
    # The captured state, not where the arm is now: compare with Fetch's own picture of it.
    fresh = make_env(task, "fetch", **options, width=160, height=120)
    fresh.reset(seed=3)
    for _ in range(2):
        fresh.step(np.array([0.6, -0.4, 0.2, 1.0], dtype=np.float32))
    expected = fresh.render()
    fresh.close()
    assert np.abs(pictures[0].astype(int) - expected).mean() < 1.0


def test_fingers_meet_the_block_where_the_kinematic_simulator_says(
    env: gym.Env[np.ndarray, np.ndarray],
) -> None:
    from teachrl.tasks.pickplace.expert import sideways_push
    from teachrl.tasks.pickplace.kinematic import CONTACT_HEIGHT

    # CONTACT_HEIGHT: where practice in the kinematic simulator pushes the block
    assert sideways_push(env, CONTACT_HEIGHT - 0.005, seed=5) > 0.05
    assert sideways_push(env, CONTACT_HEIGHT + 0.005, seed=5) < 0.005


def test_fetch_reads_its_joints_by_address_and_sees_what_the_library_sees() -> None:
    """The adapter reads Fetch's robot joints through addresses found once (``RobotJoints``),
    and the observations along random primitives are the very numbers the library's own
    name-by-name lookup gives, after contacts and grasps as at the start."""
    from gymnasium_robotics.utils import mujoco_utils

    from teachrl.tasks.pickplace.fetch import RobotJoints

    quick, library = make_fetch_env(), make_fetch_env()
    library.unwrapped._utils = mujoco_utils  # type: ignore[attr-defined]
    assert isinstance(quick.unwrapped._utils, RobotJoints)  # type: ignore[attr-defined]
    base: object = quick.unwrapped
    rng = np.random.default_rng(4)
    for env in (quick, library):
        env.reset(seed=9)
    for _ in range(60):
        action = rng.uniform(-1.0, 1.0, 4)
        a, b = quick.step(action), library.step(action)
        assert np.array_equal(a[0], b[0])
        if a[2] or a[3]:
            for env in (quick, library):
                env.reset(seed=int(rng.integers(1000)))
    names = base._model_names.joint_names  # type: ignore[attr-defined]
    mine = base._utils.robot_get_obs(base.model, base.data, names)  # type: ignore[attr-defined]
    theirs = mujoco_utils.robot_get_obs(base.model, base.data, names)  # type: ignore[attr-defined]
    assert len(mine[0]) == 15 and all(
        np.array_equal(m, t) for m, t in zip(mine, theirs, strict=True)
    )
    for env in (quick, library):
        env.close()
