"""The pick-and-place expert and a scripted demonstrator that is a non-expert on purpose.

The expert knows the right r-action in every r-state; the simulated teacher uses it to judge and
command. The demonstrator plays a person showing the task with their hand: it follows one of
several strategies (x-y first, height first, largest gap first), moves by noisy amounts with
off-axis jitter, hesitates, and makes mistakes, so its traces are sub-optimal and disagree with
each other, as the paper's human demonstrations do.
"""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym
import numpy as np

from teachrl.core.demonstrations import DemonstratorConfig as NoisyDemonstratorConfig
from teachrl.core.demonstrations import Trace, demonstrations
from teachrl.core.relational import Atom
from teachrl.tasks.pickplace import predicates as P
from teachrl.tasks.pickplace.frame import frame_from_observation
from teachrl.tasks.pickplace.kinematic import CONTACT_HEIGHT

STRATEGIES = ("xy-first", "height-first", "largest-first")


CLEARANCE = CONTACT_HEIGHT
"""Height (m) above the block's centre below which the hand's fingers meet the block (4.5 cm,
as measured on Fetch). It lies inside ``dist(h, close)``: the expert sees the exact height."""


def _over_xy(delta: np.ndarray) -> bool:
    return all(P.quality(abs(float(delta[i]))) == "over" for i in (0, 1))


def _axis_order(delta: np.ndarray, strategy: str, holding: bool) -> list[int]:
    if not holding:
        # Reaching the block: always from above, so x-y before height whatever the strategy.
        xy = sorted((0, 1), key=lambda i: -abs(delta[i]))
        return [*xy, 2]
    if strategy == "xy-first":
        return [*sorted((0, 1), key=lambda i: -abs(delta[i])), 2]
    if strategy == "height-first":
        return [2, *sorted((0, 1), key=lambda i: -abs(delta[i]))]
    return sorted(range(3), key=lambda i: -abs(delta[i]))


def expert_action(frame: dict[str, object], strategy: str = "largest-first") -> Atom:
    """The right r-action in ``frame``: open if needed, lift clear of the block when beside it,
    close the gap axis by axis, then grasp."""
    if strategy not in STRATEGIES:
        raise ValueError(f"unknown strategy {strategy!r}; choose from {STRATEGIES}")
    holding = P.is_holding(frame)
    if not holding and not P.gripper_open(frame):
        return P.RELEASE.atom
    delta = P.offsets(frame)
    if not holding and delta[2] < CLEARANCE and not _over_xy(delta):
        # Low beside the block, a sideways move would push it (off the table, in the end).
        return Atom("move", ("up",))
    for axis in _axis_order(delta, strategy, holding):
        if P.quality(abs(float(delta[axis]))) != "over":
            for name, (i, sign) in P.DIRECTIONS.items():
                if i == axis and sign * delta[axis] < 0:
                    return Atom("move", (name,))
    return P.GRASP.atom if not holding else Atom("move", ("down",))


@dataclass(frozen=True)
class DemonstratorConfig(NoisyDemonstratorConfig):
    """How a scripted non-expert demonstrates pick-and-place (a hand that moves off-axis)."""

    known = STRATEGIES
    jitter: float = 0.25
    """Off-axis motion, relative to the main motion: hands do not move along one axis."""


def demonstrate_once(
    env: gym.Env[np.ndarray, np.ndarray],
    rng: np.random.Generator,
    config: DemonstratorConfig,
    strategy: str,
) -> tuple[Trace, bool]:
    """Run one noisy demonstration on ``env``; return its trace and whether it succeeded."""
    obs, info = env.reset(seed=int(rng.integers(2**31)))
    frame = frame_from_observation(obs, 0.0)
    frames, actions, times = [frame], [], [0.0]
    success = False
    for _ in range(config.max_steps):
        u = rng.random()
        if u < config.hesitation:
            command = np.zeros(4)
            command[3] = 1.0 if P.gripper_open(frame) else -1.0
        else:
            if u < config.hesitation + config.mistake:
                atom = P.MOVES[int(rng.integers(len(P.MOVES)))].atom
            else:
                atom = expert_action(frame, strategy)
            command = P.instantiate(atom, frame, rng)
            motion = command[:3]
            size = float(np.max(np.abs(motion)))
            if size > 0:
                off_axis = np.abs(motion) < size
                motion *= max(0.2, 1.0 + config.magnitude_noise * rng.standard_normal())
                motion += config.jitter * size * rng.uniform(-1, 1, size=3) * off_axis
                command[:3] = np.clip(motion, -1, 1)
        obs, _, terminated, truncated, info = env.step(command.astype(np.float32))
        frame = frame_from_observation(obs, float(info.get("robot_time", len(frames) * 0.04)))
        frames.append(frame)
        actions.append(command)
        times.append(frame["time"])
        if terminated or truncated:
            success = bool(info.get("is_success", terminated))
            break
    return Trace(frames, actions, times, meta={"strategy": strategy, "success": success}), success


def demonstrate(
    env: gym.Env[np.ndarray, np.ndarray],
    count: int,
    rng: np.random.Generator,
    config: DemonstratorConfig | None = None,
) -> list[Trace]:
    """``count`` demonstrations by the scripted non-expert, each with a strategy drawn at random."""
    config = config or DemonstratorConfig()
    return demonstrations(
        lambda strategy: demonstrate_once(env, rng, config, strategy),
        count,
        config.strategies,
        config.tries,
        rng,
    )


def sideways_push(env: gym.Env[np.ndarray, np.ndarray], height: float, seed: int) -> float:
    """How far (m) the block moves when the open hand sweeps sideways past it ``height`` metres
    above its centre: along the fingers' axis (y), from 10 cm on one side to 10 cm on the other.

    It measures where each simulator's fingers meet the block, so that practice in the kinematic
    simulator and the robot agree (``benchmarks/bench_transfer.py --contact``).
    """
    obs, _ = env.reset(seed=seed)
    block = obs[3:6].copy()

    def reach(target: np.ndarray, obs: np.ndarray) -> np.ndarray:
        for _ in range(40):  # straight-line primitives of at most one step each
            gap = target - obs[0:3]
            if np.max(np.abs(gap)) < 0.003:
                break
            move = np.clip(gap / P.ACTION_SCALE, -1.0, 1.0)
            obs = env.step(np.array([*move, 1.0], dtype=np.float32))[0]
        return obs

    side = block + np.array([0.0, 0.10, 0.10])
    obs = reach(side, obs)
    side[2] = block[2] + height
    obs = reach(side, obs)
    obs = reach(side - np.array([0.0, 0.20, 0.0]), obs)
    return float(np.linalg.norm(obs[3:6] - block))
