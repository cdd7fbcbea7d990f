"""``teachrl experiment peers``: the report's shape on a tiny budget, resuming, and the targets."""

from __future__ import annotations

import contextlib
import json
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from typer.testing import CliRunner

from teachrl.cli import app
from teachrl.errors import MissingExtraError
from teachrl.experiments import peers
from teachrl.experiments.peers import METHODS, PeersConfig

runner = CliRunner()
needs_peers = pytest.mark.skipif(
    any(
        __import__("importlib").util.find_spec(m) is None
        for m in ("sb3_contrib", "torch", "gymnasium_robotics")
    ),
    reason="the peers extra (teachrl[peers]) or gymnasium-robotics is not installed",
)


def quick(out: Path, *extra: str) -> Any:
    """``teachrl experiment peers --quick`` on one worker (the suite runs tests side by side)."""
    return runner.invoke(
        app, ["experiment", "peers", "--quick", "--workers", "1", "--out", str(out), *extra]
    )


@needs_peers
def test_quick_run_writes_the_whole_report_and_resumes(tmp_path: Path) -> None:
    out = tmp_path / "peers"
    result = quick(out, "--seed", "3")
    assert result.exit_code == 0, result.output
    results = json.loads((out / "results.json").read_text())
    assert list(results["methods"]) == list(METHODS)
    for name, entry in results["methods"].items():
        curve = entry["curve"]
        assert curve, name
        times = [p["robot_time"] for p in curve]
        assert times == sorted(times) and times[0] >= 0, name
        assert all(0 <= p["success"] <= 1 for p in curve), name
        assert entry["wall_time"] > 0 and entry["cpu_time"] > 0, name
        assert {"to_50", "to_95"} <= set(entry)
    # The RL peers were tested at the budget, on the one robot clock. Written out, not computed
    # from the code's constants: a Fetch control period is 40 ms (gymnasium-robotics: 20 MuJoCo
    # substeps of 2 ms), and the robot moves at a quarter of the simulator's speed while it
    # learns (ISO 10218-1's reduced speed, teachers/protocol.py), so each is 0.16 s of robot time.
    for name in ("tqc-her", "sac-her"):
        last = results["methods"][name]["final"]
        assert last["steps"] == 200
        assert last["robot_time"] == pytest.approx(200 * 0.16)
    # BC costs only the demonstrations' time; DAgger adds its robot episodes.
    bc, dagger = results["methods"]["bc"]["curve"], results["methods"]["dagger"]["curve"]
    assert len(bc) == 1 and bc[0]["steps"] == 0 and bc[0]["robot_time"] > 0
    assert dagger[0]["robot_time"] == pytest.approx(bc[0]["robot_time"])
    assert dagger[-1]["steps"] >= 200 and dagger[-1]["robot_time"] > dagger[0]["robot_time"]
    # imitation's LinearBetaSchedule starts at round 0 with beta = 1: the expert drives all of
    # DAgger's first round, then 14/15 of the second.
    rounds = peers.load_checkpoints(out / "checkpoints" / "dagger-00")
    assert [(p["round"], p["beta"]) for p in rounds[1:3]] == [(1, 1.0), (2, pytest.approx(14 / 15))]
    # HIL-SERL is tested at its doubling steps up to the budget; its robot time starts from
    # the same demonstrations and adds every step it took, the operator's among them.
    hil = peers.load_checkpoints(out / "checkpoints" / "hil-serl-00")
    assert [p["steps"] for p in hil] == [50, 100, 200]
    assert hil[0]["robot_time"] > bc[0]["robot_time"]
    # In the first episode the operator takes over every wrong move of an untrained policy;
    # what it drove joins the demonstrations in the offline buffer, half of every batch.
    assert 0 < hil[0]["operator_steps"] <= hil[-1]["operator_steps"] < 200
    assert hil[0]["demonstration_pairs"] == rounds[0]["demonstration_pairs"] > 0
    for point in hil:
        assert (
            point["offline_transitions"] == point["demonstration_pairs"] + point["operator_steps"]
        )
        assert 0 < point["training_successes"] <= point["episodes"]  # the operator's, mostly
        # Two gradient steps a robot step (LeRobot's utd_ratio), from the 20th step (--quick).
        assert point["gradient_steps"] == peers.HIL_SERL_UTD * (point["steps"] - 20 + 1)
    report = (out / "report.md").read_text()
    assert "robot time to 95%" in report and "## Targets" in report
    assert (out / "figure.png").read_bytes()[:4] == b"\x89PNG"
    for label in ("TQC + HER", "teachrl HD + S + RL + FB"):
        assert label in result.output

    # Killed after TQC's model was saved but before its test was written: the rerun tests the
    # saved model without learning more, and nothing else runs again.
    last = sorted((out / "checkpoints" / "tqc-her-00").glob("0*.json"))[-1]
    last.unlink()
    stamps = {p: p.stat().st_mtime_ns for p in (out / "checkpoints").rglob("0*.json")}
    again = quick(out, "--seed", "3")
    assert again.exit_code == 0, again.output
    assert json.loads(last.read_text())["steps"] == 200
    assert all(p.stat().st_mtime_ns == t for p, t in stamps.items())

    other = quick(out, "--seed", "4")
    assert other.exit_code == 2 and "seed=3, not 4" in other.output
    # --methods chooses the jobs that run; the report still covers every finished method (it
    # used to be rewritten with the session's methods alone, and its targets emptied).
    targets = json.loads((out / "results.json").read_text())["targets"]
    fewer = quick(out, "--seed", "3", "--methods", "bc,hd-rl")
    assert fewer.exit_code == 0, fewer.output
    again = json.loads((out / "results.json").read_text())
    assert list(again["methods"]) == list(METHODS) and again["targets"] == targets != {}


@needs_peers
def test_a_raised_budget_continues_the_saved_run(tmp_path: Path) -> None:
    """Resumed with a larger --budget-steps, TQC keeps its checkpoints and its replay buffer,
    which gets the room of the new budget; any other change is still refused."""
    import pickle

    out = tmp_path / "peers"
    assert quick(out, "--methods", "tqc-her").exit_code == 0
    tqc = out / "checkpoints" / "tqc-her-00"
    first = {p.name: p.read_text() for p in tqc.glob("0*.json")}
    result = quick(out, "--methods", "tqc-her", "--budget-steps", "400")
    assert result.exit_code == 0, result.output
    points = peers.load_checkpoints(tqc)
    assert [p["steps"] for p in points] == [100, 200, 400]
    assert all((tqc / name).read_text() == text for name, text in first.items())
    saved = peers.SavedState(tqc / "state").latest()
    assert saved is not None and saved[2] is not None and saved[2]["steps"] == 400
    with saved[1].open("rb") as f:
        buffer = pickle.load(f)
    assert buffer.buffer_size == 400 and buffer.full and buffer.pos == 0
    assert not (buffer.observations["observation"][:, 0] == 0).all(axis=1).any()
    raised = json.loads((out / "experiment.json").read_text())["raised"]
    assert [(r["setting"], r["from"], r["to"]) for r in raised] == [("budget_steps", 200, 400)]
    lower = quick(out, "--methods", "tqc-her", "--budget-steps", "300")
    assert lower.exit_code == 2 and "budget_steps=400, not 300" in lower.output


@needs_peers
def test_a_run_killed_between_checkpoints_resumes_from_its_last_save(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Killed after the state save at 150 steps (checkpoints at 100 and 200): the rerun learns
    only the 50 steps left, from that save, and its clock goes on from the save's; no call to
    learn leaves a log directory behind."""
    import tempfile

    out = tmp_path / "peers"
    (tmp_path / "tmp").mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "tmp"))
    saving = peers.SavedState.save
    saves: list[int] = []

    def save_then_die(self: peers.SavedState, model: Any, clock: tuple[float, float]) -> None:
        saving(self, model, clock)
        saves.append(int(model.num_timesteps))
        if model.num_timesteps == 150:
            raise KeyboardInterrupt  # the process is killed right after this save

    monkeypatch.setattr(peers.SavedState, "save", save_then_die)
    # 3 test tasks, as --quick has: each is up to 600 control periods.
    config = PeersConfig(out=out, quick=True, budget_steps=200, test_episodes=3, workers=1)
    # Tested with the horizon BC, DAgger and teachrl get on the adapter (100 primitives of at
    # most 6 control periods), not raw Fetch's 50 control periods.
    testing = peers.goal_success
    horizons: list[int] = []

    def goal_success(predict: Any, env: Any, seeds: Any) -> float:
        horizons.append(env.spec.max_episode_steps)
        return testing(predict, env, seeds)

    monkeypatch.setattr(peers, "goal_success", goal_success)
    with pytest.raises(KeyboardInterrupt):
        peers.run_sb3(config, METHODS["tqc-her"], 0)
    state = out / "checkpoints" / "tqc-her-00" / "state"
    assert saves == [50, 100, 150]
    assert sorted(p.name for p in state.iterdir()) == [
        "buffer-000000150.pkl",
        "clock-000000150.json",
        "model-000000150.zip",
    ]
    clock = json.loads((state / "clock-000000150.json").read_text())
    saves.clear()
    peers.run_sb3(config, METHODS["tqc-her"], 0)
    assert saves == [200]
    points = peers.load_checkpoints(out / "checkpoints" / "tqc-her-00")
    assert [p["steps"] for p in points] == [100, 200]
    assert points[1]["cpu_time"] > clock["cpu_time"] > points[0]["cpu_time"]
    assert horizons == [600, 600] and [p["test_horizon"] for p in points] == [600, 600]
    assert not list((tmp_path / "tmp").glob("SB3-*"))


@needs_peers
def test_cloning_learns_from_centimetres_on_top_of_metres() -> None:
    """BC's policy sees positions near 1.3 m whose difference of a centimetre or two decides the
    move (as on Fetch): it learns the move because its inputs are standardized (unscaled, it
    agrees about half the time)."""
    rng = np.random.default_rng(0)
    obs = 1.3 + 0.02 * rng.standard_normal((400, 2))
    acts = np.where(obs[:, :1] > obs[:, 1:], 0.8, -0.8)
    policy = peers.ClonedPolicy(2, 1, seed=0)
    policy.train(obs, acts, epochs=10)
    test = 1.3 + 0.02 * rng.standard_normal((200, 2))
    moves = np.array([policy.act(o) for o in test])[:, 0]
    agree = np.mean(np.sign(moves) == np.where(test[:, 0] > test[:, 1], 1, -1))
    assert agree >= 0.9


@needs_peers
def test_every_method_is_tested_on_the_same_tasks(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The peers' held-out seeds are the tasks the paper experiment's run_repetition tests
    teachrl on (the seeds its test resets the robot with), and the standard env's reset with
    each poses the adapter's block and goal. teachrl's checkpoint has the repetition's robot
    time: its demonstrations on the robot clock and its real episodes."""
    from teachrl.experiments import paper
    from teachrl.session import evaluation
    from teachrl.session.training import LearnConfig
    from teachrl.tasks import get_task, make_env

    config = PeersConfig(out=tmp_path / "peers", test_episodes=4, teachrl_episodes=1)
    evaluating, repeating = evaluation.evaluate, paper.run_repetition
    resets: list[list[int]] = []  # one list per call of evaluate, in order
    records: list[Any] = []

    def evaluate(table: Any, task: Any, cfg: Any, *args: Any, env: Any = None, **kw: Any) -> Any:
        own = env is None
        env = make_env(task, cfg.env, **cfg.env_options) if own else env
        seeds: list[int] = []
        reset = env.reset

        def recorded(*a: Any, seed: Any = None, **k: Any) -> Any:
            seeds.append(seed)
            return reset(*a, seed=seed, **k)

        env.reset = recorded
        try:
            return evaluating(table, task, cfg, *args, env=env, **kw)
        finally:
            del env.reset
            resets.append(seeds)
            if own:
                env.close()

    def run_repetition(*args: Any) -> Any:
        records.append(repeating(*args))
        return records[-1]

    monkeypatch.setattr(evaluation, "evaluate", evaluate)
    monkeypatch.setattr(paper, "run_repetition", run_repetition)
    peers.run_teachrl(config, METHODS["hd-rl"], 0)
    seeds = peers.held_out_seeds(config, 0)
    assert len(seeds) == 4 and resets and resets[-1] == seeds  # the final test is the last
    (record,) = records
    (point,) = peers.load_checkpoints(peers.run_dir(config.out, "hd-rl", 0))
    assert point["demo_time"] == record.demo_time > 0
    # 4 robot seconds per simulated second of demonstration (the teaching speed is a quarter).
    episodes = sum(e.robot_time for e in record.episodes)
    assert point["robot_time"] == pytest.approx(4 * record.demo_time + episodes)

    task = get_task(LearnConfig().task)
    standard, robot = peers.benchmark_of(config).make(), make_env(task, "fetch")
    try:
        for seed in seeds:
            goal_obs, _ = standard.reset(seed=seed)
            frame = task.frame(robot.reset(seed=seed)[0], 0.0)
            np.testing.assert_allclose(goal_obs["achieved_goal"], frame["object"], atol=1e-6)
            np.testing.assert_allclose(goal_obs["desired_goal"], frame["goal"], atol=1e-9)
    finally:
        standard.close()
        robot.close()


def measured(out: Path, method: str) -> list[dict[str, Any]]:
    """Repetition 0's checkpoints of ``method``, but for the wall and CPU times a resumed run
    spends differently."""
    points = peers.load_checkpoints(out / "checkpoints" / f"{method}-00")
    return [{k: v for k, v in p.items() if k not in ("wall_time", "cpu_time")} for p in points]


@contextlib.contextmanager
def killed_in_save(monkeypatch: pytest.MonkeyPatch, nth: int) -> Iterator[list[dict[str, Any]]]:
    """Inside, the ``nth`` :meth:`~teachrl.experiments.peers.RunState.save` raises
    KeyboardInterrupt before its one atomic write, as a process killed then; yields what each
    save was asked to save. Saving is itself again after the block."""
    saving, asked = peers.RunState.save, []

    def save(self: peers.RunState, **state: Any) -> None:
        asked.append(state)
        if len(asked) == nth:
            raise KeyboardInterrupt
        saving(self, **state)

    with monkeypatch.context() as patched:
        patched.setattr(peers.RunState, "save", save)
        yield asked


@needs_peers
def test_a_killed_hil_serl_run_goes_on_from_its_last_save_as_if_it_had_not_stopped(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Killed in the middle of its second save (after its checkpoint at 100 steps), the rerun
    goes on from the first save, at an episode's end before 100, measures the checkpoint at
    100 again and every one after it, and finds what a run that never stopped finds: the
    networks, buffers, counters and random generators all came back."""

    def config(out: Path) -> PeersConfig:
        return PeersConfig(out=out, quick=True, budget_steps=200, test_episodes=3, workers=1)

    whole, killed = tmp_path / "whole", tmp_path / "killed"
    peers.run_hil_serl(config(whole), METHODS["hil-serl"], 0)
    with killed_in_save(monkeypatch, 2) as saves, pytest.raises(KeyboardInterrupt):
        peers.run_hil_serl(config(killed), METHODS["hil-serl"], 0)
    assert [p["steps"] for p in measured(killed, "hil-serl")] == [50, 100]
    assert 50 <= saves[0]["steps"] < 100 < saves[1]["steps"] < 200
    peers.run_hil_serl(config(killed), METHODS["hil-serl"], 0)
    assert [p["steps"] for p in measured(killed, "hil-serl")] == [50, 100, 200]
    assert measured(killed, "hil-serl") == measured(whole, "hil-serl")


@needs_peers
def test_dagger_goes_on_from_its_last_round_when_killed_or_given_a_larger_budget(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Killed in the save after its fourth round (a tested one), DAgger goes on from the third
    round's end and tests the fourth again; given a larger budget afterwards, it goes on from
    its last round before the old budget (the one that ended past it is done again, uncut).
    Every checkpoint is what one uninterrupted run at the larger budget measures."""

    def config(out: Path, budget: int) -> PeersConfig:
        return PeersConfig(out=out, quick=True, budget_steps=budget, test_episodes=3, workers=1)

    whole, killed = tmp_path / "whole", tmp_path / "killed"
    peers.run_cloning(config(whole, 800), METHODS["dagger"], 0)
    with killed_in_save(monkeypatch, 4), pytest.raises(KeyboardInterrupt):
        peers.run_cloning(config(killed, 400), METHODS["dagger"], 0)
    assert [p["round"] for p in measured(killed, "dagger")] == [0, 1, 2, 4]
    peers.run_cloning(config(killed, 400), METHODS["dagger"], 0)
    cut = measured(killed, "dagger")
    assert cut[-1]["steps"] >= 400 and cut[:-1] == measured(whole, "dagger")[: len(cut) - 1]
    peers.run_cloning(config(killed, 800), METHODS["dagger"], 0)
    assert measured(killed, "dagger") == measured(whole, "dagger")
    assert measured(whole, "dagger")[-1]["steps"] >= 800


@needs_peers
def test_hil_serl_batches_are_half_demonstrations_and_operator_steps() -> None:
    """RLPD's symmetric sampling, as HIL-SERL's learner does it: half of every batch from the
    robot's own steps, half from the demonstrations and the operator's steps, once there are
    any (rewards mark where each sample came from)."""
    sb3 = pytest.importorskip("stable_baselines3")
    from gymnasium import spaces

    box = spaces.Box(-1.0, 1.0, (2,), np.float32)
    online = peers.mixed_buffer(sb3)(100, box, box, "cpu")
    offline = sb3.common.buffers.ReplayBuffer(100, box, box, "cpu")
    online.offline = offline

    def fill(buffer: Any, reward: float) -> None:
        for _ in range(20):
            x = np.zeros((1, 2), np.float32)
            buffer.add(x, x, x, np.array([reward]), np.array([False]), [{}])

    fill(online, 0.0)
    assert float(online.sample(64).rewards.sum()) == 0.0  # nothing offline yet: all online
    fill(offline, 1.0)
    batch = online.sample(64)
    assert batch.observations.shape == (64, 2)
    assert float(batch.rewards.sum()) == 32.0


@needs_peers
def test_hil_serl_steps_end_at_the_goal_or_a_failure_and_bootstrap_past_a_time_limit() -> None:
    """The sparse reward is 1 only on success; an episode that ends (the goal, a drop) is
    terminal, one cut by the time limit is not (its value is bootstrapped), as SB3 reads it."""
    sb3 = pytest.importorskip("stable_baselines3")
    from gymnasium import spaces

    box = spaces.Box(-np.inf, np.inf, (2,), np.float32)
    buffer = sb3.common.buffers.ReplayBuffer(10, box, spaces.Box(-1, 1, (1,)), "cpu")
    steps = peers._Transitions(np.array([[0.0, 10.0], [2.0, 30.0]]))
    here, there = {"p": np.array([1.0, 20.0]), "time": 0.0}, {"p": np.array([2.0, 30.0])}
    np.testing.assert_allclose(steps.of(there), [1.0, 1.0])
    for success, end, cut in ((True, True, False), (False, True, False), (False, False, True)):
        steps.add(buffer, steps.of(here), steps.of(there), [0.5], success, end, cut)
    assert buffer.rewards[:3, 0].tolist() == [1.0, 0.0, 0.0]
    assert buffer.dones[:3, 0].tolist() == [1.0, 1.0, 1.0]
    assert buffer.timeouts[:3, 0].tolist() == [0.0, 0.0, 1.0]  # only the cut one bootstraps
    np.testing.assert_allclose(buffer.observations[0, 0], [0.0, 0.0])  # mid-range: 0


def test_the_operator_fades_as_the_simulated_teacher_does() -> None:
    from teachrl.teachers.simulated import SimulatedTeacherConfig

    teacher = SimulatedTeacherConfig()
    for episode in (0, 7, 15, 40, 10**4):
        assert peers.takeover_chance(episode) == pytest.approx(
            teacher.rate_at(episode) / teacher.rate
        )
    assert peers.takeover_chance(0) == 1.0
    assert peers.takeover_chance(10**4) == pytest.approx(teacher.floor / teacher.rate)


@needs_peers
def test_hil_serls_operator_takes_over_as_often_as_its_chance_says(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The run itself, not the formula: never, always, and only in the first episode."""
    asked: list[int] = []

    def driven(chance: Callable[[int], float], out: str) -> int:
        def spied(episode: int) -> float:
            asked.append(episode)
            return chance(episode)

        monkeypatch.setattr(peers, "takeover_chance", spied)
        config = PeersConfig(out=tmp_path / out, quick=True, budget_steps=100, test_episodes=1)
        peers.run_hil_serl(config, METHODS["hil-serl"], 0)
        return int(measured(tmp_path / out, "hil-serl")[-1]["operator_steps"])

    assert driven(lambda episode: 0.0, "never") == 0
    assert asked  # it was asked, on wrong moves, and said no
    always = driven(lambda episode: 1.0, "always")
    assert always > 0
    first = driven(lambda episode: 1.0 if episode == 0 else 0.0, "first")
    assert 0 < first <= always
    assert max(asked) >= 1  # it went past the first episode, where the chance was 0


def test_the_zoo_settings_are_read_from_rl_zoo3() -> None:
    from importlib.metadata import distribution

    import yaml

    entry = peers.zoo_entry("tqc", "FetchPickAndPlace-v1")
    path = distribution("rl-zoo3").locate_file("rl_zoo3/hyperparams/tqc.yml")
    assert entry == yaml.safe_load(Path(str(path)).read_text())["FetchPickAndPlace-v1"]
    kwargs = peers.zoo_kwargs(entry, budget=5000, quick=False)
    assert kwargs["replay_buffer_class"].__name__ == "HerReplayBuffer"
    assert isinstance(kwargs["policy_kwargs"], dict)
    assert isinstance(kwargs["replay_buffer_kwargs"], dict)
    assert kwargs["buffer_size"] == 5000  # capped: a buffer that never fills holds the same
    assert not set(peers.ENTRY_KEYS_NOT_FOR_THE_CONSTRUCTOR) & set(kwargs)


def test_robot_time_counts_the_demonstrations_on_the_robot_clock() -> None:
    """2 s of demonstration at the teaching speed (a quarter of the simulator's) are 8 s of
    robot time, beside 3 s and 4.5 s of real episodes (already on the robot clock)."""
    from types import SimpleNamespace

    episodes = [SimpleNamespace(robot_time=3.0), SimpleNamespace(robot_time=4.5)]
    record: Any = SimpleNamespace(demo_time=2.0, episodes=episodes)
    assert peers.robot_time_of(record) == pytest.approx(15.5)
    nothing: Any = SimpleNamespace(demo_time=0.0, episodes=[])
    assert peers.robot_time_of(nothing) == 0.0


@needs_peers
def test_bc_costs_its_demonstrations_on_the_robot_clock(tmp_path: Path) -> None:
    config = PeersConfig(out=tmp_path / "peers", quick=True, test_episodes=2)
    _, traces = peers.demonstrations_of(config, 0)
    demo_time = sum(t.times[-1] - t.times[0] for t in traces)  # their timestamps: simulator's
    peers.run_cloning(config, METHODS["bc"], 0)
    (point,) = peers.load_checkpoints(peers.run_dir(config.out, "bc", 0))
    assert demo_time > 0 and point["steps"] == 0
    assert point["demo_time"] == pytest.approx(demo_time)
    assert point["robot_time"] == pytest.approx(4 * demo_time)  # a quarter of the speed


def test_a_missing_extra_names_it(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setitem(sys.modules, "sb3_contrib", None)  # import fails
    with pytest.raises(MissingExtraError, match=r"teachrl\[peers\]"):
        peers.prepare(PeersConfig(out=tmp_path / "x", methods=("tqc-her",)))
    result = runner.invoke(app, ["experiment", "peers", "--out", str(tmp_path / "y")])
    assert result.exit_code == 2 and "teachrl[peers]" in result.output


def curve(*points: tuple[float, float]) -> list[dict[str, float]]:
    return [{"robot_time": t, "success": s, "steps": t / 0.04} for t, s in points]


def entry(points: list[dict[str, float]]) -> dict[str, Any]:
    hits = {
        f"to_{round(100 * level)}": peers.first_reaching(points, level) for level in (0.5, 0.95)
    }
    return {"curve": points, "final": points[-1], **hits}


def test_the_report_shows_each_methods_repetitions_and_their_spread(tmp_path: Path) -> None:
    """Three HIL-SERL repetitions and one of BC: the curve is their mean with the lowest and
    highest repetition beside it (the figure's band), over the checkpoints all three reached,
    and the table says how many repetitions each method had."""
    config = PeersConfig(out=tmp_path, reps=3, methods=("bc", "hil-serl"))
    scores = {0: [0.04, 0.09], 1: [0.04, 0.03], 2: [0.10, 0.12, 0.5]}  # rep 2 went further
    for rep, successes in scores.items():
        for i, success in enumerate(successes):
            peers.write_json_atomic(
                peers.run_dir(tmp_path, "hil-serl", rep) / f"{i:04d}.json",
                {
                    "index": i,
                    "steps": 250 * (i + 1),
                    "robot_time": 100.0 * (i + 1),
                    "success": success,
                    "wall_time": 1.0,
                    "cpu_time": 1.0,
                },
            )
    peers.write_json_atomic(
        peers.run_dir(tmp_path, "bc", 0) / "0000.json",
        {
            "index": 0,
            "steps": 0,
            "robot_time": 30.0,
            "success": 0.04,
            "wall_time": 1.0,
            "cpu_time": 1.0,
        },
    )
    results = peers.write_report(config)
    hil = results["methods"]["hil-serl"]
    assert hil["repetitions"] == 3 and len(hil["curve"]) == 2
    last = hil["final"]
    assert last["success"] == pytest.approx(0.08)
    assert (last["success_low"], last["success_high"]) == (pytest.approx(0.03), 0.12)
    table = (tmp_path / "report.md").read_text()
    assert "| HIL-SERL (operator takeovers) | 3 |" in table and "8% (3%–12%)" in table
    bc_row = next(line for line in table.splitlines() if line.startswith("| BC |"))
    assert bc_row.startswith("| BC | 1 |") and "4% (" not in bc_row
    assert (tmp_path / "figure.png").read_bytes()[:4] == b"\x89PNG"


def test_the_targets_follow_the_issue() -> None:
    teach = entry(curve((5, 0.6), (20, 0.96)))
    # TQC reaches 95% at 150x teachrl's robot time: met.
    methods = {"hd-s-rl-fb": teach, "tqc-her": entry(curve((100, 0.0), (3000, 0.97)))}
    t = peers.targets(methods)
    assert t["tqc_over_teachrl"] == pytest.approx(150) and t["met"] is True
    # It reaches 95% at 50x: not met.
    methods["tqc-her"] = entry(curve((100, 0.1), (1000, 0.99)))
    assert peers.targets(methods)["met"] is False
    # Never reaches it, but was measured beyond 100x (2000 s) at 50%: met, read at the first
    # checkpoint with at least 100x teachrl's robot time.
    methods["tqc-her"] = entry(curve((1900, 0.4), (2500, 0.5), (4000, 0.9)))
    t = peers.targets(methods)
    assert t["tqc_success_at_100x"] == pytest.approx(0.5) and t["met"] is True
    # A budget that stops short of 100x cannot judge it.
    methods["tqc-her"] = entry(curve((400, 0.05)))
    assert peers.targets(methods)["met"] is None
    assert "not judged" in peers.targets_md({"targets": peers.targets(methods)})
    # BC and DAgger are read at teachrl's robot time to 95%.
    methods["bc"] = entry(curve((5, 0.02)))
    methods["dagger"] = entry(curve((5, 0.02), (15, 0.3), (60, 0.8)))
    t = peers.targets(methods)
    assert t["bc_success_at_teachrl_95"] == pytest.approx(0.02)
    assert t["dagger_success_at_teachrl_95"] == pytest.approx(0.3)
    # And HIL-SERL, whose first checkpoint may come after it.
    methods["hil-serl"] = entry(curve((40, 0.04), (80, 0.5)))
    t = peers.targets(methods)
    assert t["hil-serl_success_at_teachrl_95"] is None
    assert "HIL-SERL at teachrl's robot time to 95%: no checkpoint that early." in (
        peers.targets_md({"targets": t})
    )


@needs_peers
def test_a_device_torch_does_not_see_is_refused(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Stable-Baselines3 ran on the CPU without a word when --device cuda had no GPU."""
    import torch

    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    args = ["experiment", "peers", "--quick", "--out", str(tmp_path / "p"), "--methods", "bc"]
    result = runner.invoke(app, [*args, "--device", "cuda"])
    assert result.exit_code == 2
    assert result.output.strip() == (
        "error: --device cuda: torch sees 0 CUDA device(s) here; use --device cpu"
    )
    assert not (tmp_path / "p").exists()
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    monkeypatch.setattr(torch.cuda, "device_count", lambda: 1)
    result = runner.invoke(app, [*args, "--device", "cuda:1"])
    assert result.exit_code == 2 and "cuda:1: torch sees 1 CUDA device(s)" in result.output


def test_bad_settings_are_one_line_errors(tmp_path: Path) -> None:
    result = runner.invoke(app, ["experiment", "peers", "--out", str(tmp_path), "--methods", "ppo"])
    assert result.exit_code == 2 and "unknown method 'ppo'" in result.output
    result = runner.invoke(
        app, ["experiment", "peers", "--out", str(tmp_path), "--budget-steps", "3"]
    )
    assert (
        result.exit_code == 2
        and "budget_steps (--budget-steps) must be at least 100" in result.output
    )


def test_a_method_reaches_a_level_when_it_stays_there() -> None:
    """The peers' milestones were the first checkpoint at the level, a second definition beside
    the experiment's (every later one at it too): a curve touching 95% once reached it."""
    points = curve((10, 0.2), (20, 0.96), (40, 0.9), (80, 0.97), (160, 1.0))
    hit = peers.first_reaching(points, 0.95)
    assert hit is not None and hit["robot_time"] == 80
    assert peers.first_reaching(curve((10, 0.96), (20, 0.5)), 0.95) is None
    assert peers.first_reaching(points, 0.5) == points[1]
