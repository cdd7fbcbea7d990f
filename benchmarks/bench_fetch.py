"""Speed of the Fetch adapter against raw FetchPickAndPlace-v4, measured in the same run.

One adapter step (a primitive) runs as many Fetch control steps as the arm needs, so the figures
are: primitives per second (what the learner sees), control steps per second through the adapter
against raw Fetch replaying exactly the same control commands from the same seeds (so both see
the same states and contacts), and the adapter's own overhead: its time beyond Fetch's own steps
(timed inside the same run) as a percentage of those steps (target at most 10%). Adapter runs and
raw replays are interleaved so that machine noise hits both alike. A third run of the same
primitives puts back the library's name-by-name joint lookup (``RobotJoints`` undone), so the
speed-up of reading the joints by address is measured in the same run too.

With ``--expert N`` it also runs the scripted expert (``expert_action`` + ``instantiate``) on N
random Fetch tasks and prints its success and its primitives and control periods per episode.

Run: ``.venv/bin/python benchmarks/bench_fetch.py [--steps 2000] [--repeats 5] [--expert 300]``
"""

from __future__ import annotations

import argparse
import time
import warnings
from typing import Any

import gymnasium as gym
import numpy as np
from rich.console import Console
from rich.table import Table

from teachrl.tasks.pickplace import predicates as P
from teachrl.tasks.pickplace.expert import expert_action
from teachrl.tasks.pickplace.fetch import FETCH_ID, PrimitiveExecutor, make_fetch_env
from teachrl.tasks.pickplace.frame import frame_from_observation


class StepRecorder(gym.Wrapper[Any, np.ndarray, Any, np.ndarray]):
    """Sits between the adapter and Fetch: times Fetch's own steps and records what it was sent."""

    def __init__(self, env: gym.Env[Any, np.ndarray]) -> None:
        super().__init__(env)
        self.spent = 0.0
        self.calls: list[tuple[str, Any]] = []

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        self.calls.append(("reset", kwargs.get("seed")))
        return self.env.reset(**kwargs)

    def step(self, action: np.ndarray) -> tuple[Any, Any, bool, bool, dict[str, Any]]:
        self.calls.append(("step", np.array(action, copy=True)))
        start = time.perf_counter()
        out = self.env.step(action)
        self.spent += time.perf_counter() - start
        return out


def adapter(
    steps: int, seed: int, library_joints: bool = False
) -> tuple[float, float, int, list[tuple[str, Any]]]:
    """Run ``steps`` expert primitives through the adapter (with ``library_joints``, reading
    Fetch's joints as gymnasium-robotics does, by name at every control step).

    Returns (adapter seconds, seconds inside Fetch's own step, control steps, Fetch's calls).
    """
    env = make_fetch_env(max_episode_steps=10**6)
    if library_joints:
        from gymnasium_robotics.utils import mujoco_utils

        env.unwrapped._utils = mujoco_utils  # type: ignore[attr-defined]
    executor = env
    while not isinstance(executor, PrimitiveExecutor):
        executor = executor.env  # type: ignore[assignment]
    recorder = StepRecorder(executor.env)
    executor.env = recorder
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed)
    recorder.spent = 0.0  # time primitives only, not the (uncounted) moves to the start
    spent = 0.0
    control = 0
    for _ in range(steps):
        frame = frame_from_observation(obs)
        command = P.instantiate(expert_action(frame), frame, rng).astype(np.float32)
        start = time.perf_counter()
        obs, _, terminated, truncated, info = env.step(command)
        spent += time.perf_counter() - start
        control += int(info["control_steps"])
        if terminated or truncated:
            inside = recorder.spent
            obs, _ = env.reset()
            recorder.spent = inside
    env.close()
    return spent, recorder.spent, control, recorder.calls


def raw_fetch(calls: list[tuple[str, Any]]) -> tuple[float, int]:
    """Replay the adapter's calls on raw FetchPickAndPlace-v4: the same states, no adapter.

    Returns (seconds spent in steps, steps).
    """
    import gymnasium_robotics

    gym.register_envs(gymnasium_robotics)
    env = gym.make(FETCH_ID, max_episode_steps=10**9)
    spent = 0.0
    count = 0
    for kind, value in calls:
        if kind == "reset":
            env.reset(seed=value)
            continue
        start = time.perf_counter()
        env.step(value)
        spent += time.perf_counter() - start
        count += 1
    env.close()
    return spent, count


def expert_episodes(count: int, first_seed: int = 1000) -> tuple[float, float, float]:
    """The expert on ``count`` random Fetch tasks (reset seeds from ``first_seed``): its success
    rate and its mean primitives and control periods per episode."""
    env = make_fetch_env()
    successes, primitives, periods = 0, 0, 0
    for seed in range(first_seed, first_seed + count):
        rng = np.random.default_rng(seed)
        obs, info = env.reset(seed=seed)
        while True:
            frame = frame_from_observation(obs)
            command = P.instantiate(expert_action(frame), frame, rng).astype(np.float32)
            obs, _, terminated, truncated, info = env.step(command)
            primitives += 1
            if terminated or truncated:
                break
        successes += bool(info["is_success"])
        periods += round(float(info["robot_time"]) / env.control_period)  # type: ignore[attr-defined]
    env.close()
    return successes / count, primitives / count, periods / count


def main() -> None:
    """Interleave raw and adapter repetitions and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2000, help="primitives per repetition")
    parser.add_argument("--repeats", type=int, default=5, help="repetitions of each")
    parser.add_argument(
        "--expert", type=int, default=0, help="also run the expert on this many random tasks"
    )
    args = parser.parse_args()
    warnings.filterwarnings("ignore")
    raw_rates, prim_rates, ctrl_rates, overheads, ratios = [], [], [], [], []
    library_rates, speedups = [], []
    for rep in range(args.repeats):
        # Interleaved: each adapter run is followed at once by its raw replay.
        t_adapter, t_inside, control, calls = adapter(args.steps, seed=rep)
        t_library, _, library_control, _ = adapter(args.steps, seed=rep, library_joints=True)
        assert library_control == control, "the joint lookup changed what the arm did"
        library_rates.append(args.steps / t_library)
        speedups.append(t_library / t_adapter)
        t_raw, raw_steps = raw_fetch(calls)
        raw_per_step = t_raw / raw_steps
        adapter_per_control = t_adapter / control
        raw_rates.append(raw_steps / t_raw)
        prim_rates.append(args.steps / t_adapter)
        ctrl_rates.append(control / t_adapter)
        # The adapter's own time: all of its step but what Fetch's step took, same states.
        overheads.append(100.0 * (t_adapter - t_inside) / t_inside)
        ratios.append(adapter_per_control / raw_per_step)

    def cell(values: list[float], fmt: str = "{:,.0f}") -> str:
        return f"{fmt.format(float(np.median(values)))} (±{fmt.format(float(np.std(values)))})"

    table = Table(title=f"Fetch adapter vs raw {FETCH_ID} ({args.repeats} interleaved repetitions)")
    table.add_column("measure")
    table.add_column("median (± sd)", justify="right")
    table.add_row("raw Fetch control steps/s", cell(raw_rates))
    table.add_row("adapter primitives/s", cell(prim_rates))
    table.add_row("adapter primitives/s, the library's joint lookup", cell(library_rates))
    table.add_row("speed-up of reading joints by address", cell(speedups, "{:.2f}x"))
    table.add_row("adapter control steps/s", cell(ctrl_rates))
    table.add_row(
        "control steps per primitive", f"{np.median(ctrl_rates) / np.median(prim_rates):.2f}"
    )
    table.add_row("time per control step, adapter / raw replay", cell(ratios, "{:.3f}"))
    table.add_row("adapter overhead, % of Fetch step time", cell(overheads, "{:.1f}"))
    Console().print(table)
    if args.expert:
        success, primitives, periods = expert_episodes(args.expert)
        Console().print(
            f"expert on {args.expert} random Fetch tasks: {success:.1%} success, "
            f"{primitives:.1f} primitives and {periods:.1f} control periods per episode"
        )


if __name__ == "__main__":
    main()
