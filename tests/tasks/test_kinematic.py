"""The kinematic simulator: Gymnasium contract, working area, grasp, drop, speed of the sampler."""

import gymnasium as gym
import numpy as np
from gymnasium.utils.env_checker import check_env

import teachrl.tasks  # noqa: F401  (registers the env ids)
from teachrl.tasks.pickplace import predicates as P
from teachrl.tasks.pickplace.expert import DemonstratorConfig, demonstrate, expert_action
from teachrl.tasks.pickplace.frame import frame_from_observation
from teachrl.tasks.pickplace.kinematic import KinematicPickPlaceEnv


def test_env_contract_and_registration() -> None:
    check_env(KinematicPickPlaceEnv(), skip_render_check=True)
    env = gym.make("teachrl/PickPlaceKinematic-v0")
    obs, info = env.reset(seed=3)
    assert obs.shape == (10,) and info["robot_time"] == 0.0


def test_random_actions_never_leave_the_working_area() -> None:
    env = KinematicPickPlaceEnv(max_episode_steps=10_000)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    refused = 0
    for _ in range(3000):
        obs, reward, term, trunc, info = env.step(rng.uniform(-1, 1, 4).astype(np.float32))
        g = obs[:3]
        assert np.all(g >= P.WORKSPACE_LOW - 1e-9) and np.all(g <= P.WORKSPACE_HIGH + 1e-9)
        refused += info["out_of_bounds"]
        if info["out_of_bounds"]:
            assert reward == -10.0
        if term or trunc:
            env.reset()
    assert refused > 0  # the test did push against the edges


def test_the_expert_picks_and_places_on_every_task() -> None:
    env = KinematicPickPlaceEnv()
    rng = np.random.default_rng(0)
    for seed in range(30):
        obs, _ = env.reset(seed=seed)
        for _ in range(100):
            f = frame_from_observation(obs)
            obs, _, term, trunc, info = env.step(P.instantiate(expert_action(f), f, rng))
            if term or trunc:
                break
        assert info["is_success"], f"expert failed on task {seed}"


def test_releasing_away_from_the_goal_drops_the_object_and_ends_the_episode() -> None:
    env = KinematicPickPlaceEnv()
    obs, _ = env.reset(seed=1)
    f = frame_from_observation(obs)
    env.reset(seed=1, options={"gripper": f["object"].copy()})
    obs, *_ = env.step(np.array([0, 0, 0, -1.0], dtype=np.float32))
    assert P.is_holding(frame_from_observation(obs))
    obs, reward, term, _, info = env.step(np.array([0, 0, 0, 1.0], dtype=np.float32))
    assert info["dropped"] and term and reward == -10.0


def test_the_demonstrator_is_noisy_and_uses_several_strategies() -> None:
    env = KinematicPickPlaceEnv()
    traces = demonstrate(env, 12, np.random.default_rng(0), DemonstratorConfig())
    assert len({t.meta["strategy"] for t in traces}) >= 2
    assert sum(t.meta["success"] for t in traces) >= 10
    lengths = [len(t) for t in traces]
    assert max(lengths) > min(lengths)
    # noise: some commands are not pure one-axis motions
    jitter = [a for t in traces for a in t.actions if np.count_nonzero(np.abs(a[:3]) > 1e-9) > 1]
    assert jitter


def test_fingertips_push_the_block_up_to_their_reach_above_its_top() -> None:
    from teachrl.tasks.pickplace.expert import sideways_push
    from teachrl.tasks.pickplace.kinematic import CONTACT_HEIGHT

    env = KinematicPickPlaceEnv(max_episode_steps=1000)
    assert sideways_push(env, CONTACT_HEIGHT - 0.005, seed=1) > 0.05  # pushed along
    assert sideways_push(env, CONTACT_HEIGHT + 0.005, seed=1) == 0.0  # the fingers pass over it
