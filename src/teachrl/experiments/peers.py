"""teachrl side by side with what a user would pick instead, on the same robot and tasks.

``teachrl experiment peers`` trains, per repetition (one seed):

- **TQC+HER** and **SAC+HER** (Stable-Baselines3, sb3-contrib) on the task's standard
  environment itself (:attr:`teachrl.tasks.base.Benchmark`: ``FetchPickAndPlace-v4``), with the
  RL Zoo's published hyper-parameters read from the installed ``rl-zoo3`` package;
- **BC** and **DAgger** from the same noisy demonstrations teachrl gets, on the robot adapter's
  raw observation (no relational abstraction); DAgger's expert is the task's scripted expert;
- **HIL-SERL**'s recipe on the same adapter and demonstrations: SAC whose batches are half
  demonstrations and the steps of a simulated operator (the scripted expert) who takes over
  wrong moves, with a sparse success reward (:func:`run_hil_serl`);
- teachrl's **hd-rl** and **hd-s-rl-fb**, through the paper experiment's own
  :func:`~teachrl.experiments.paper.run_repetition`.

Every method is evaluated at checkpoints along its robot time, with no teacher and a
deterministic policy, on the same held-out tasks (the reset seeds of
:func:`teachrl.session.evaluation.evaluation_seeds` for the repetition's seed, which pose the
same block and goal on the standard environment and on the adapter; TQC and SAC get the
adapter's horizon there, :func:`test_horizon`). Robot time is one clock: every method's motion,
its demonstrations' included, at the teaching speed (:func:`on_robot_clock`). Each checkpoint is
written atomically to ``DIR/checkpoints/<method>-<rep>/<index>.json`` the moment it is measured,
with the model state it continues from (``state/``, also saved every :data:`STATE_EVERY` steps
between checkpoints, with the run's clock; HIL-SERL's at the first episode's end after each
:data:`STATE_EVERY` steps, and DAgger's after each round: :class:`RunState`), so a killed run
resumes where it stopped. The report (``report.md``, ``figure.png``, ``results.json``) is
rewritten from the files after every checkpoint, so it is current even for a run that was
stopped.

The peers are an optional extra (``teachrl[peers]``), imported only inside their adapters.
"""

from __future__ import annotations

import dataclasses
import io
import json
import re
import time as wallclock
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from teachrl.errors import UserError, at_least, require
from teachrl.experiments.metrics import on_robot_clock, policy_convergence
from teachrl.experiments.paper import DEFAULT_EPISODES, _plain, code_version, repetition_seed
from teachrl.experiments.records import RepetitionRecord
from teachrl.storage.files import write_bytes_atomic, write_json_atomic, write_text_atomic


@dataclass(frozen=True)
class Method:
    """One arm of the comparison."""

    name: str
    label: str
    kind: str
    """``sb3`` (off-policy RL with hindsight replay), ``bc``, ``dagger``, ``hil-serl`` or
    ``teachrl``."""
    algorithm: str = ""
    """The sb3 algorithm (``tqc``, ``sac``) or the teachrl condition."""


METHODS: dict[str, Method] = {
    m.name: m
    for m in (
        Method("tqc-her", "TQC + HER", "sb3", "tqc"),
        Method("sac-her", "SAC + HER", "sb3", "sac"),
        Method("bc", "BC", "bc"),
        Method("dagger", "DAgger (expert labels)", "dagger"),
        Method("hil-serl", "HIL-SERL (operator takeovers)", "hil-serl"),
        Method("hd-rl", "teachrl HD + RL", "teachrl", "hd-rl"),
        Method("hd-s-rl-fb", "teachrl HD + S + RL + FB", "teachrl", "hd-s-rl-fb"),
    )
}
"""Every method, by name, in the report's order."""

DEFAULT_BUDGET_STEPS = 10_000
"""Environment steps per RL peer and repetition: TQC+HER and SAC+HER each run about 4 steps a
second on one core here, so both take about 45 minutes side by side on 2 cores; the other
methods add a few minutes."""
ZOO_ALGORITHM_FILES = {"tqc": "tqc", "sac": "tqc"}
"""Which rl-zoo3 hyper-parameter file each sb3 algorithm reads: the Zoo publishes no SAC entry for
Fetch pick-and-place (its ``sac.yml`` has only FetchReach), so SAC takes TQC's (the same
off-policy settings; TQC adds truncated distributional critics)."""
ENTRY_KEYS_NOT_FOR_THE_CONSTRUCTOR = ("n_timesteps", "policy", "normalize", "env_wrapper")
BC_EPOCHS = 200
"""Epochs of behaviour cloning on the demonstrations (5 demonstrations are a few hundred pairs:
200 epochs bring the training loss to its floor)."""
BC_NET = (32, 32)
"""imitation's BC default policy (``FeedForward32Policy``): an MLP of two 32-unit layers."""
BC_BATCH = 32
BC_ENT_WEIGHT = 1e-3
BC_LR = 1e-3
DAGGER_RAMPDOWN = 15
"""imitation's ``LinearBetaSchedule`` default: in collection round ``r`` (counted from 0, as
imitation's ``round_num``) the expert drives with probability ``1 - r / 15``, so the first round
is all the expert's, and never from round 15 on."""
DAGGER_MIN_EPISODES = 3
DAGGER_MIN_STEPS = 500
"""imitation's ``SimpleDAggerTrainer`` defaults: each round collects at least 3 episodes and 500
steps."""
DAGGER_EPOCHS = 4
"""imitation's ``DAggerTrainer`` default: BC epochs on the aggregate after each round."""
STATE_EVERY = 1000
"""Environment steps between two saves of an RL peer's model and replay buffer: the checkpoints
double, so without them a run killed on its way from 32,000 to 64,000 steps would lose up to
hours of one core; a save costs about a second."""
TEACHRL_CHECKPOINTS = (1, 2, 3, 5, 8, 12, 18, 27, 40, 60, 90, 150)
"""Real episodes after which teachrl's policy is tested (each is one paper repetition of that
length: the paper experiment tests only the final policy)."""


@dataclass(frozen=True)
class PeersConfig:
    """What ``teachrl experiment peers`` does."""

    out: Path = Path("runs/peers")
    env: str = "fetch"
    """The robot environment (its task must have a :attr:`~teachrl.tasks.base.Benchmark`)."""
    seed: int = 0
    reps: int = 1
    budget_steps: int = DEFAULT_BUDGET_STEPS
    """Environment steps per RL peer (control periods), and robot primitives for DAgger and
    HIL-SERL."""
    methods: tuple[str, ...] = tuple(METHODS)
    test_episodes: int = 100
    demos: int = 5
    teachrl_episodes: int = DEFAULT_EPISODES
    """Real episodes of teachrl's longest checkpoint (the paper experiment's default)."""
    quick: bool = False
    """A tiny run that checks the report's shape: small networks and batches, few tests. Its
    numbers are not results."""
    workers: int = 2
    device: str = "cpu"
    """Where the RL peers' networks run (``cpu``, ``cuda``, ``auto``); BC and DAgger use the CPU."""

    def __post_init__(self) -> None:
        for name in ("reps", "workers"):
            at_least(name, getattr(self, name), 1)
        for name in ("test_episodes", "demos", "teachrl_episodes"):  # no flags: Python only
            at_least(name, getattr(self, name), 1, flag=False)
        at_least("budget_steps", self.budget_steps, 100)
        for name in self.methods:
            if name not in METHODS:
                raise UserError(f"unknown method {name!r}; choose from {', '.join(METHODS)}")
        if not self.methods or len(set(self.methods)) != len(self.methods):
            raise ValueError("methods must be given once each")
        if not re.fullmatch(r"cpu|auto|mps|cuda(:\d+)?", self.device):
            raise UserError(f"--device {self.device!r}: choose cpu, cuda (or cuda:N), mps or auto")

    def identity(self) -> dict[str, Any]:
        """The settings that decide the results (a resumed run must agree on them)."""
        skip = {"out", "workers", "reps", "methods", "device"}
        return {
            f.name: _plain(getattr(self, f.name))
            for f in dataclasses.fields(self)
            if f.name not in skip
        }


def checkpoint_steps(budget: int, first: int = 500) -> list[int]:
    """Environment steps at which an RL peer is tested: doubling from ``first``, and the budget.

    >>> checkpoint_steps(5000)
    [500, 1000, 2000, 4000, 5000]
    """
    steps, s = [], min(first, budget)
    while s < budget:
        steps.append(s)
        s *= 2
    return [*steps, budget]


# --------------------------------------------------------------------------- checkpoint files


def run_dir(out: Path, method: str, rep: int) -> Path:
    """Where one (method, repetition)'s checkpoints and state are kept."""
    return out / "checkpoints" / f"{method}-{rep:02d}"


def load_checkpoints(directory: Path) -> list[dict[str, Any]]:
    """The checkpoints measured so far, in order."""
    if not directory.is_dir():
        return []
    points = []
    for path in sorted(directory.glob("[0-9]*.json")):
        try:
            points.append(json.loads(path.read_text(encoding="utf-8")))
        except (OSError, ValueError):
            continue  # written atomically: only a foreign file can be unreadable
    return sorted(points, key=lambda p: int(p["index"]))


class Recorder:
    """Keeps one run's clock across resumes and writes each checkpoint as it is measured."""

    def __init__(self, config: PeersConfig, method: str, rep: int) -> None:
        self.config = config
        self.method = method
        self.rep = rep
        self.dir = run_dir(config.out, method, rep)
        self.code = code_version()  # the code this job runs, asked before a checkout moves on
        self.done = load_checkpoints(self.dir)
        last = self.done[-1] if self.done else {}
        self.resume_clock(float(last.get("wall_time", 0.0)), float(last.get("cpu_time", 0.0)))

    def restart(self) -> None:
        """Forget the checkpoints measured so far: the run starts again from nothing."""
        for path in self.dir.glob("[0-9]*.json"):
            path.unlink()
        self.done.clear()

    def go_on_from(self, steps: int, clock: tuple[float, float]) -> None:
        """Go on from a state saved at ``steps`` with the run's ``clock`` (wall, CPU): the
        checkpoints measured after it are forgotten, to be measured again."""
        for point in self.done[:]:
            if point["steps"] > steps:
                (self.dir / f"{int(point['index']):04d}.json").unlink()
                self.done.remove(point)
        self.resume_clock(*clock)

    @property
    def state_dir(self) -> Path:
        return self.dir / "state"

    def resume_clock(self, wall: float, cpu: float) -> None:
        """Go on from ``wall`` and ``cpu`` seconds (the last checkpoint's, or those of a state
        saved after it)."""
        self._wall0, self._cpu0 = wall, cpu
        self._start, self._cpu = wallclock.perf_counter(), wallclock.process_time()

    def clock(self) -> tuple[float, float]:
        """Wall and CPU seconds this run has cost, over every resume."""
        return (
            self._wall0 + wallclock.perf_counter() - self._start,
            self._cpu0 + wallclock.process_time() - self._cpu,
        )

    def record(self, steps: int, robot_time: float, success: float, **extra: Any) -> None:
        """Write the next checkpoint (and rewrite the report)."""
        wall, cpu = self.clock()
        point = {
            "method": self.method,
            "rep": self.rep,
            "index": len(self.done),
            "steps": int(steps),
            "robot_time": float(robot_time),
            "success": float(success),
            "wall_time": wall,
            "cpu_time": cpu,
            "code": self.code,  # which commit measured it: a resumed run may span several
            **extra,
        }
        write_json_atomic(self.dir / f"{len(self.done):04d}.json", point)
        self.done.append(point)
        write_report(self.config)


# --------------------------------------------------------------------------- shared pieces


def held_out_seeds(config: PeersConfig, rep: int) -> list[int]:
    """The reset seeds of the held-out tasks every method is tested on: those the paper
    experiment's test of repetition ``rep`` uses."""
    from teachrl.session.evaluation import evaluation_seeds

    return evaluation_seeds(repetition_seed(config.seed, rep), config.test_episodes)


def demonstrations_of(config: PeersConfig, rep: int) -> tuple[Any, list[Any]]:
    """The task and the demonstrations teachrl's runs of repetition ``rep`` get: the same call of
    :func:`~teachrl.session.training.learn`, with no episodes."""
    from teachrl.session.training import LearnConfig, learn

    learned = learn(
        LearnConfig(
            env="kinematic",
            condition="hd-rl",
            demos=config.demos,
            episodes=0,
            seed=repetition_seed(config.seed, rep),
        )
    )
    return learned.task, learned.demonstrations


def frame_vector(frame: dict[str, Any]) -> np.ndarray:
    """A frame's readings as one flat vector (its raw observation, without the time)."""
    return np.concatenate(
        [np.ravel(np.asarray(v, dtype=float)) for k, v in frame.items() if k != "time"]
    )


def benchmark_of(config: PeersConfig) -> Any:
    """The standard environment behind ``config.env``, or a user error."""
    from teachrl.session.training import LearnConfig
    from teachrl.tasks import get_task

    task = get_task(LearnConfig().task)
    benchmarks: dict[str, Any] = dict(getattr(task, "benchmarks", {}))
    if config.env not in benchmarks:
        raise UserError(
            f"environment {config.env!r} has no standard environment for the RL peers; "
            f"choose from {', '.join(benchmarks) or 'none'}"
        )
    return benchmarks[config.env]


def _torch_single_thread() -> Any:
    torch: Any = require("torch", "peers")
    torch.set_num_threads(1)  # one core per run: the machine is shared, runs go side by side
    return torch


# --------------------------------------------------------------------------- TQC / SAC + HER


def zoo_entry(algorithm: str, env_id: str) -> dict[str, Any]:
    """The RL Zoo's hyper-parameters for ``env_id``, read from the installed ``rl-zoo3``'s
    ``hyperparams/<file>.yml`` (without importing rl-zoo3, whose own imports are heavy)."""
    from importlib.metadata import PackageNotFoundError, distribution

    yaml: Any = require("yaml", "peers")
    name = ZOO_ALGORITHM_FILES[algorithm]
    try:
        path = Path(str(distribution("rl-zoo3").locate_file(f"rl_zoo3/hyperparams/{name}.yml")))
    except PackageNotFoundError:
        raise UserError(
            "rl-zoo3 is not installed (its hyper-parameter files are read): "
            "pip install --no-deps rl-zoo3"
        ) from None
    entries = yaml.safe_load(path.read_text(encoding="utf-8"))
    if env_id not in entries:
        raise UserError(f"{path} has no entry for {env_id}")
    return dict(entries[env_id])


def zoo_kwargs(entry: dict[str, Any], budget: int, quick: bool) -> dict[str, Any]:
    """Constructor arguments from a Zoo entry, the way the Zoo turns them into arguments.

    The Zoo writes ``policy_kwargs`` and ``replay_buffer_kwargs`` as Python expressions
    (``dict(net_arch=[512, 512, 512], n_critics=2)``) and ``eval``s them; here they are evaluated
    with nothing but ``dict`` in scope. ``buffer_size`` is capped at the budget: a buffer that
    never fills holds the same transitions, and a checkpoint of it stays small.
    """
    sb3: Any = require("stable_baselines3", "peers")
    kwargs: dict[str, Any] = {}
    for key, value in entry.items():
        if key in ENTRY_KEYS_NOT_FOR_THE_CONSTRUCTOR:
            continue
        if key.endswith("_kwargs") and isinstance(value, str):
            value = eval(value, {"__builtins__": {}}, {"dict": dict})  # the Zoo's own format
        if key == "replay_buffer_class":
            value = getattr(sb3, value)
        kwargs[key] = value
    if entry.get("normalize"):
        raise UserError("the Zoo entry normalises observations, which this runner does not do")
    kwargs["buffer_size"] = min(int(kwargs.get("buffer_size", budget)), budget)
    if quick:  # shape only: small enough for the test suite
        kwargs["batch_size"] = 32
        kwargs["policy_kwargs"] = {**kwargs.get("policy_kwargs", {}), "net_arch": [32, 32]}
        kwargs["learning_starts"] = 50
    return kwargs


def grow_buffer(buffer: Any, size: int) -> None:
    """Give a replay buffer room for ``size`` transitions, keeping those it holds in place.

    A run resumed with a larger ``--budget-steps`` continues from its saved buffer, which was
    capped at the old budget. Every per-transition array (``shape[0]`` the old size, in the
    buffer or in one of its dictionaries of arrays) is extended with empty rows, so the buffer
    samples what it sampled before and fills on as a buffer of ``size`` from the start would. A
    buffer that has wrapped around is left as it is (its oldest transitions are gone already);
    one that has just filled (a run that reached its old budget) continues after its last row.
    """
    old = int(buffer.buffer_size)
    if size <= old or (buffer.full and buffer.pos != 0):
        return

    def grown(value: Any) -> Any:
        if not (isinstance(value, np.ndarray) and value.ndim and value.shape[0] == old):
            return value
        extra = np.zeros((size - old, *value.shape[1:]), dtype=value.dtype)
        if value.dtype == object:  # the infos hindsight replay recomputes rewards with
            extra = np.empty((size - old, *value.shape[1:]), dtype=object)
            for index in np.ndindex(extra.shape):
                extra[index] = {}
        return np.concatenate([value, extra])

    for name, value in list(vars(buffer).items()):
        if isinstance(value, dict):
            setattr(buffer, name, {k: grown(v) for k, v in value.items()})
        else:
            setattr(buffer, name, grown(value))
    if buffer.full:
        buffer.full, buffer.pos = False, old
    buffer.buffer_size = size


def test_horizon(config: PeersConfig) -> int:
    """Control periods an RL peer gets per held-out task on the standard environment: as many as
    the longest episode of the robot adapter that BC, DAgger and teachrl are tested on (its
    ``max_episode_steps`` primitives of at most 6 control periods each, its
    ``max_control_periods``: 100 x 6 = 600), not the standard environment's own 50, which the
    peers train with."""
    from teachrl.session.training import LearnConfig
    from teachrl.tasks import get_task, make_env

    robot = make_env(get_task(LearnConfig().task), config.env)
    try:
        return int(robot.get_wrapper_attr("max_control_periods"))
    finally:
        robot.close()


def goal_success(predict: Callable[[Any], np.ndarray], env: Any, seeds: Sequence[int]) -> float:
    """Share of tasks (reset seeds) on the standard environment in which the policy brings the
    block within the env's threshold of the goal at some step (the adapter's success ends the
    episode there)."""
    wins = 0
    for seed in seeds:
        obs, _ = env.reset(seed=int(seed))
        while True:
            obs, _, terminated, truncated, info = env.step(predict(obs))
            if info.get("is_success"):
                wins += 1
                break
            if terminated or truncated:
                break
    return wins / len(seeds)


def run_sb3(config: PeersConfig, method: Method, rep: int) -> None:
    """TQC or SAC with hindsight replay on the standard environment, tested at doubling steps."""
    _torch_single_thread()
    sb3: Any = require("stable_baselines3", "peers")
    contrib: Any = require("sb3_contrib", "peers")
    benchmark = benchmark_of(config)
    recorder = Recorder(config, method.name, rep)
    targets = checkpoint_steps(config.budget_steps, 100 if config.quick else 500)
    if len(recorder.done) >= len(targets):
        return
    entry = zoo_entry(method.algorithm, benchmark.zoo_id)
    cls = contrib.TQC if method.algorithm == "tqc" else sb3.SAC
    env = benchmark.make()
    horizon = test_horizon(config)
    test_env = benchmark.make(max_episode_steps=horizon)  # the adapter's horizon, not Fetch's 50
    dt = float(env.unwrapped.dt)
    state = SavedState(recorder.state_dir)
    saved = state.latest()
    if saved is not None:  # saved between checkpoints, or before a checkpoint's test was written
        model_path, buffer_path, clock = saved
        model = cls.load(model_path, env=env, device=config.device)
        model.load_replay_buffer(buffer_path)
        if clock is not None and int(clock["steps"]) == model.num_timesteps:
            recorder.resume_clock(float(clock["wall_time"]), float(clock["cpu_time"]))
        # A budget raised on resume: the buffer gets the room a run started with it would have.
        size = zoo_kwargs(entry, config.budget_steps, config.quick)["buffer_size"]
        grow_buffer(model.replay_buffer, size)
        model.buffer_size = model.replay_buffer.buffer_size
    else:
        recorder.restart()  # no state to continue from: start the run again
        model = cls(
            entry["policy"],
            env,
            seed=repetition_seed(config.seed, rep) % 2**31,
            device=config.device,
            verbose=0,
            **zoo_kwargs(entry, config.budget_steps, config.quick),
        )
    # Stable-Baselines3 makes a new log directory under the system's temporary directory at
    # each call to learn unless the model has a logger of its own: one that writes nothing.
    model.set_logger(sb3.common.logger.Logger(None, []))
    seeds = held_out_seeds(config, rep)
    every = 50 if config.quick else STATE_EVERY
    for target in targets[len(recorder.done) :]:
        while model.num_timesteps < target:
            # Learning in pieces continues the same episode and schedules (the model keeps its
            # last observation), so it learns what one call to the target would.
            upto = min(target, (model.num_timesteps // every + 1) * every)
            model.learn(upto - model.num_timesteps, reset_num_timesteps=False)
            state.save(model, recorder.clock())
        success = goal_success(lambda o: model.predict(o, deterministic=True)[0], test_env, seeds)
        recorder.record(
            model.num_timesteps,
            on_robot_clock(model.num_timesteps * dt),
            success,
            test_horizon=horizon,
        )
    env.close()
    test_env.close()


class SavedState:
    """An RL peer's model, replay buffer and clock, saved together in one directory.

    Each save writes ``model-<steps>.zip``, ``buffer-<steps>.pkl`` and, last,
    ``clock-<steps>.json``, which marks the three complete; then it removes the older saves.
    So a process killed in the middle of a save leaves the previous one to resume from.
    ``model.zip`` and ``buffer.pkl`` without a clock are the format of runs saved before there
    were saves between checkpoints.
    """

    def __init__(self, directory: Path) -> None:
        self.dir = directory

    def _paths(self, steps: int) -> tuple[Path, Path, Path]:
        return (
            self.dir / f"model-{steps:09d}.zip",
            self.dir / f"buffer-{steps:09d}.pkl",
            self.dir / f"clock-{steps:09d}.json",
        )

    def latest(self) -> tuple[Path, Path, dict[str, Any] | None] | None:
        """The newest complete save (model, buffer, clock), or None when there is none."""
        for marker in sorted(self.dir.glob("clock-*.json"), reverse=True):
            model, buffer, _ = self._paths(int(marker.stem.split("-")[1]))
            if model.exists() and buffer.exists():
                return model, buffer, json.loads(marker.read_text(encoding="utf-8"))
        model, buffer = self.dir / "model.zip", self.dir / "buffer.pkl"
        if model.exists() and buffer.exists():
            return model, buffer, None
        return None

    def save(self, model: Any, clock: tuple[float, float]) -> None:
        """Save the model and its buffer at its current step count, then drop older saves."""
        steps = int(model.num_timesteps)
        model_path, buffer_path, marker = self._paths(steps)
        for path, save in ((model_path, model.save), (buffer_path, model.save_replay_buffer)):
            data = io.BytesIO()
            save(data)
            write_bytes_atomic(path, data.getvalue())
        wall, cpu = clock
        write_json_atomic(marker, {"steps": steps, "wall_time": wall, "cpu_time": cpu})
        for path in self.dir.iterdir():
            if path not in (model_path, buffer_path, marker):
                path.unlink()


# --------------------------------------------------------------------------- BC / DAgger


class ClonedPolicy:
    """Behaviour cloning as the ``imitation`` library does it, on Stable-Baselines3's policy.

    imitation (1.0.1, the last release) pins gymnasium 0.29 and Stable-Baselines3 2.2, so it
    cannot be installed beside teachrl; this is its ``BC`` with its defaults: an
    ``ActorCriticPolicy`` of two 32-unit layers, the loss ``-log π(a|s) - 0.001·entropy``, Adam at
    0.001, batches of 32, and the mean action at test time. Its inputs are standardized by the
    mean and spread of the pairs it is trained on (refitted at each :meth:`train`, as a user's
    scaler would be): positions of about a metre that differ by centimetres are otherwise
    nothing a small network learns from (``docs/peers.md``).
    """

    def __init__(self, obs_size: int, act_size: int, seed: int) -> None:
        torch = _torch_single_thread()
        require("stable_baselines3", "peers")
        from gymnasium import spaces
        from stable_baselines3.common.policies import ActorCriticPolicy

        torch.manual_seed(seed)
        self.torch = torch
        self.rng = np.random.default_rng(seed)
        self.policy = ActorCriticPolicy(
            spaces.Box(-np.inf, np.inf, (obs_size,), np.float32),
            spaces.Box(-1.0, 1.0, (act_size,), np.float32),
            lr_schedule=lambda _: BC_LR,
            net_arch=list(BC_NET),
        )
        self.mean, self.scale = np.zeros(obs_size), np.ones(obs_size)

    def _standard(self, obs: np.ndarray) -> np.ndarray:
        return ((obs - self.mean) / self.scale).astype(np.float32)

    def train(self, obs: np.ndarray, acts: np.ndarray, epochs: int) -> float:
        """``epochs`` passes over (obs, acts); returns the last batch's loss."""
        torch = self.torch
        self.mean, self.scale = obs.mean(axis=0), obs.std(axis=0) + 1e-6
        o = torch.as_tensor(self._standard(obs))
        a = torch.as_tensor(np.clip(acts, -1, 1), dtype=torch.float32)
        loss_value = float("nan")
        self.policy.set_training_mode(True)
        for _ in range(epochs):
            order = self.rng.permutation(len(o))
            for i in range(0, len(o), BC_BATCH):
                batch = torch.as_tensor(order[i : i + BC_BATCH])
                _, log_prob, entropy = self.policy.evaluate_actions(o[batch], a[batch])
                loss = -log_prob.mean() - BC_ENT_WEIGHT * entropy.mean()  # type: ignore[union-attr]
                self.policy.optimizer.zero_grad()
                loss.backward()
                self.policy.optimizer.step()
                loss_value = float(loss.detach())
        self.policy.set_training_mode(False)
        return loss_value

    def act(self, obs: np.ndarray) -> np.ndarray:
        action, _ = self.policy.predict(self._standard(obs), deterministic=True)
        return np.asarray(action, dtype=float)

    def state(self) -> dict[str, Any]:
        """What :meth:`restore` needs to act and train on as this policy would."""
        return {
            "policy": self.policy.state_dict(),
            "optimizer": self.policy.optimizer.state_dict(),
            "rng": self.rng.bit_generator.state,
            "mean": self.mean,
            "scale": self.scale,
        }

    def restore(self, state: dict[str, Any]) -> None:
        self.policy.load_state_dict(state["policy"])
        self.policy.optimizer.load_state_dict(state["optimizer"])
        self.rng.bit_generator.state = state["rng"]
        self.mean, self.scale = state["mean"], state["scale"]


def robot_success(
    act: Callable[[np.ndarray], np.ndarray], task: Any, env: Any, seeds: Sequence[int]
) -> float:
    """Share of held-out tasks the policy completes on the robot adapter."""
    wins = 0
    for seed in seeds:
        obs, info = env.reset(seed=int(seed))
        while True:
            obs, _, terminated, truncated, info = env.step(
                act(frame_vector(task.frame(obs, 0.0))).astype(np.float32)
            )
            if terminated or truncated:
                wins += bool(info.get("is_success"))
                break
    return wins / len(seeds)


def run_cloning(config: PeersConfig, method: Method, rep: int) -> None:
    """BC from the demonstrations and, for DAgger, rounds of expert-labelled robot episodes."""
    from teachrl.tasks import make_env

    recorder = Recorder(config, method.name, rep)
    if recorder.done and (method.kind == "bc" or recorder.done[-1]["steps"] >= config.budget_steps):
        return  # finished before
    rounds_to_test = set(checkpoint_steps(10**9, 1)) | {0}
    task, traces = demonstrations_of(config, rep)
    demo_time = float(sum(t.duration for t in traces))  # their timestamps: the simulator's clock
    obs = [frame_vector(f) for t in traces for f in t.frames[:-1]]
    acts = [np.asarray(a, dtype=float) for t in traces for a in t.actions]
    seed = repetition_seed(config.seed, rep) % 2**31
    policy = ClonedPolicy(len(obs[0]), len(acts[0]), seed)
    env = make_env(task, config.env)
    seeds = held_out_seeds(config, rep)
    rng = np.random.default_rng(seed)
    # demo_time as the traces' timestamps give it (the simulator's clock); robot_time has it on
    # the robot clock.
    extra = {"demo_time": demo_time, "demonstration_pairs": len(obs)}
    state = RunState(recorder.state_dir, "dagger")
    saved = state.load() if method.kind == "dagger" else None
    if saved is None:  # a new run, or one killed before its first round's end: from the start
        policy.train(np.array(obs), np.array(acts), 5 if config.quick else BC_EPOCHS)
        steps, robot_time, round_ = 0, on_robot_clock(demo_time), 0
        recorder.restart()
        success = robot_success(policy.act, task, env, seeds)
        recorder.record(0, robot_time, success, round=0, **extra)
        if method.kind == "bc":
            env.close()
            return
    else:  # on from the end of its last round (a raised budget too: see the save below)
        policy.restore(saved["policy"])
        obs, acts = list(saved["obs"]), list(saved["acts"])
        rng.bit_generator.state = saved["rng"]
        steps, robot_time, round_ = saved["steps"], saved["robot_time"], saved["round"]
        recorder.go_on_from(steps, saved["clock"])
    min_steps = 50 if config.quick else DAGGER_MIN_STEPS
    while steps < config.budget_steps:
        # imitation's LinearBetaSchedule of its round_num, which counts collection rounds from
        # 0 (β = 1: the first round is the expert's); ``round_`` counts them from 1 (round 0 is
        # the policy cloned from the demonstrations alone).
        beta = min(1.0, max(0.0, (DAGGER_RAMPDOWN - round_) / DAGGER_RAMPDOWN))
        round_ += 1
        collected = episodes = 0
        while (episodes < DAGGER_MIN_EPISODES or collected < min_steps) and (
            steps + collected < config.budget_steps
        ):
            o, info = env.reset(seed=int(rng.integers(2**31)))
            while True:
                frame = task.frame(o, 0.0)
                label = task.instantiate(task.expert(frame), frame, rng)
                obs.append(frame_vector(frame))
                acts.append(np.asarray(label, dtype=float))
                command = label if rng.random() < beta else policy.act(obs[-1])
                o, _, terminated, truncated, info = env.step(np.asarray(command, np.float32))
                collected += 1
                if terminated or truncated:
                    break
            robot_time += on_robot_clock(float(info.get("robot_time", 0.0)))
            episodes += 1
        steps += collected
        pairs = np.array(obs), np.array(acts)  # the aggregate, once: trained on and saved
        policy.train(*pairs, DAGGER_EPOCHS)
        if round_ in rounds_to_test or steps >= config.budget_steps:
            success = robot_success(policy.act, task, env, seeds)
            recorder.record(steps, robot_time, success, round=round_, beta=beta, **extra)
        if steps < config.budget_steps:  # the budget cut the last round short: not saved
            state.save(
                policy=policy.state(),
                obs=pairs[0],
                acts=pairs[1],
                rng=rng.bit_generator.state,
                steps=steps,
                robot_time=robot_time,
                round=round_,
                clock=recorder.clock(),
            )
    env.close()


# --------------------------------------------------------------------------- HIL-SERL

HIL_SERL_BATCH = 256
"""Transitions per gradient step: half from the online buffer, half from the offline one (as
LeRobot's learner splits its batch when it has demonstrations)."""
HIL_SERL_UTD = 2
HIL_SERL_GAMMA = 0.97
HIL_SERL_TEMPERATURE = 0.01
HIL_SERL_LEARNING_STARTS = 100
"""Gradient steps per robot step, discount, initial entropy temperature (then learned) and
robot steps before the first gradient step: the settings of LeRobot's HIL-SERL example
configurations (``utd_ratio``, ``discount``, ``temperature_init``,
``online_step_before_learning``); its networks have two 256-unit layers with SiLU, as here."""
HIL_SERL_TAKEOVER = 5
"""Primitives the simulated operator drives once it takes over (HIL-SERL's person holds the
controller for a stretch of steps, then hands back)."""


def takeover_chance(episode: int) -> float:
    """Probability that the simulated operator takes over a wrong move in ``episode`` (from 0):
    the default simulated teacher's intervention rate then, relative to its first episode's, so
    the operator fades as teachrl's teacher does (halving every 15 episodes towards 5%).

    >>> [round(takeover_chance(episode), 3) for episode in (0, 15, 10**4)]
    [1.0, 0.525, 0.05]
    """
    from teachrl.teachers.simulated import SimulatedTeacherConfig

    teacher = SimulatedTeacherConfig()
    return teacher.rate_at(episode) / teacher.rate


def mixed_buffer(sb3: Any) -> Any:
    """Stable-Baselines3's replay buffer with HIL-SERL's symmetric sampling (from RLPD): once
    its ``offline`` buffer (the demonstrations and every step the operator drove) holds any,
    a batch is half from its own transitions (every robot step) and half from ``offline``."""
    torch = _torch_single_thread()
    from stable_baselines3.common.buffers import ReplayBuffer
    from stable_baselines3.common.type_aliases import ReplayBufferSamples

    class MixedReplayBuffer(ReplayBuffer):  # type: ignore[misc]
        offline: Any = None

        def sample(self, batch_size: int, env: Any = None) -> Any:
            if self.offline is None or self.offline.size() == 0:
                return super().sample(batch_size, env)
            half = batch_size // 2
            online = super().sample(batch_size - half, env)
            offline = self.offline.sample(half, env)
            return ReplayBufferSamples(
                *(_joined(torch, a, b) for a, b in zip(online, offline, strict=True))
            )

    return MixedReplayBuffer


def _joined(torch: Any, a: Any, b: Any) -> Any:
    """One field of two batches, end to end (a field sb3 leaves unset stays unset)."""
    if (a is None) != (b is None):
        raise ValueError("the two buffers' batches differ in their fields")
    return None if a is None else torch.cat([a, b])


class _Transitions:
    """Adds robot steps to an SAC buffer in HIL-SERL's terms: observations scaled to [-1, 1]
    over the demonstrations' range (LeRobot's ``MIN_MAX`` normalization by its dataset's
    statistics) and a sparse reward, 1 on success (HIL-SERL's reward classifier; here the
    simulator's own success)."""

    def __init__(self, shown: np.ndarray) -> None:
        low, high = shown.min(axis=0), shown.max(axis=0)
        self.mean, self.scale = (high + low) / 2, np.maximum((high - low) / 2, 1e-6)

    def standard(self, vector: np.ndarray) -> np.ndarray:
        return ((vector - self.mean) / self.scale).astype(np.float32)

    def of(self, frame: Any) -> np.ndarray:
        """A frame's observation as the networks see it."""
        return self.standard(frame_vector(frame))

    def add(
        self,
        buffer: Any,
        seen: np.ndarray,
        after: np.ndarray,
        action: Any,
        success: bool,
        end: bool,
        cut: bool,
    ) -> None:
        """One step from observation ``seen`` to ``after`` (each :meth:`of` a frame); ``end``:
        terminal, ``cut``: the time limit."""
        buffer.add(
            seen[None],
            after[None],
            np.asarray(action, np.float32)[None],
            np.array([float(success)]),
            np.array([end or cut]),
            [{"TimeLimit.truncated": cut and not end}],
        )


_BUFFER_FIELDS = ("observations", "next_observations", "actions", "rewards", "dones", "timeouts")


def _buffer_contents(buffer: Any) -> dict[str, np.ndarray]:
    """The transitions an SAC buffer holds, field by field (it never wraps here: it is as large
    as the run's budget)."""
    n = buffer.buffer_size if buffer.full else buffer.pos
    return {name: getattr(buffer, name)[:n] for name in _BUFFER_FIELDS}  # views: saved at once


def _refill(buffer: Any, contents: dict[str, np.ndarray]) -> None:
    """Put back what :func:`_buffer_contents` took (into a buffer at least as large)."""
    n = len(contents["rewards"])
    if n > buffer.buffer_size:
        raise ValueError(f"a saved buffer of {n} transitions does not fit {buffer.buffer_size}")
    for name in _BUFFER_FIELDS:
        getattr(buffer, name)[:n] = contents[name]
    buffer.pos, buffer.full = n % buffer.buffer_size, n == buffer.buffer_size


class RunState:
    """A peer's whole state in one file, written atomically, so a killed run goes on exactly as
    if it had not stopped: what the run passes to :meth:`save`, and every global random
    generator it draws from (NumPy's, which Stable-Baselines3's buffers sample with, torch's,
    which samples SAC's actions, and Python's). HIL-SERL and DAgger save at the end of a
    training episode or a round; the next episode's reset seed comes from their own generator,
    saved with the rest, and the adapter draws a task from that seed alone, so a resumed run
    repeats the uninterrupted one's checkpoints to the last digit."""

    def __init__(self, directory: Path, name: str) -> None:
        self.path = directory / f"{name}.pt"

    def save(self, **state: Any) -> None:
        import random

        import torch

        state |= {"numpy": np.random.get_state(), "torch": torch.get_rng_state()}
        state["random"] = random.getstate()
        data = io.BytesIO()
        torch.save(state, data)
        write_bytes_atomic(self.path, data.getvalue())

    def load(self) -> dict[str, Any] | None:
        """The saved state, the global generators already restored; None when there is none."""
        import random

        import torch

        if not self.path.exists():
            return None
        state: dict[str, Any] = torch.load(self.path, weights_only=False)  # written by save
        np.random.set_state(state.pop("numpy"))
        torch.set_rng_state(state.pop("torch"))
        random.setstate(state.pop("random"))
        return state


def _sac_state(model: Any, online: Any, offline: Any) -> dict[str, Any]:
    """An SAC learner's networks with their optimizers and temperature, and both its buffers."""
    return {
        "parameters": model.get_parameters(),
        "log_ent_coef": model.log_ent_coef.detach().clone(),
        "n_updates": int(model._n_updates),
        "online": _buffer_contents(online),
        "offline": _buffer_contents(offline),
    }


def _restore_sac(model: Any, online: Any, offline: Any, state: dict[str, Any]) -> None:
    import torch

    model.set_parameters(state["parameters"], exact_match=True)
    with torch.no_grad():
        model.log_ent_coef.copy_(state["log_ent_coef"])
    model._n_updates = state["n_updates"]
    _refill(online, state["online"])
    _refill(offline, state["offline"])


def run_hil_serl(config: PeersConfig, method: Method, rep: int) -> None:
    """HIL-SERL's recipe (Luo et al. 2024, as LeRobot runs it) on the robot adapter: SAC whose
    batches are half demonstrations and operator steps, a sparse success reward, and a
    simulated operator, the task's scripted expert, who takes over a wrong move (one the task
    would not call right, :meth:`~teachrl.tasks.base.Task.acceptable`) for
    :data:`HIL_SERL_TAKEOVER` primitives. SAC's other settings are Stable-Baselines3's defaults
    (Adam at 3e-4, soft target updates of 0.005, two critics, as LeRobot's); what differs from
    LeRobot's SAC is in ``docs/peers.md``. Its networks run on the CPU."""
    import gymnasium as gym
    from gymnasium import spaces

    from teachrl.tasks import make_env

    torch = _torch_single_thread()
    sb3: Any = require("stable_baselines3", "peers")
    recorder = Recorder(config, method.name, rep)
    if recorder.done and recorder.done[-1]["steps"] >= config.budget_steps:
        return  # finished before
    task, traces = demonstrations_of(config, rep)
    demo_time = float(sum(t.duration for t in traces))  # the simulator's clock
    shown = np.array([frame_vector(f) for t in traces for f in t.frames])
    steps_of = _Transitions(shown)
    actions = len(traces[0].actions[0])

    class Spaces(gym.Env[np.ndarray, np.ndarray]):
        """What SAC is built for; it never steps it (the loop below does)."""

        observation_space = spaces.Box(-np.inf, np.inf, (shown.shape[1],), np.float32)
        action_space = spaces.Box(-1.0, 1.0, (actions,), np.float32)

    seed = repetition_seed(config.seed, rep) % 2**31
    model = sb3.SAC(
        "MlpPolicy",
        Spaces(),
        seed=seed,
        device="cpu",
        verbose=0,
        buffer_size=config.budget_steps,
        batch_size=32 if config.quick else HIL_SERL_BATCH,
        gamma=HIL_SERL_GAMMA,
        ent_coef=f"auto_{HIL_SERL_TEMPERATURE}",
        target_entropy=-actions / 2,  # LeRobot's; sb3's default is -actions
        replay_buffer_class=mixed_buffer(sb3),
        policy_kwargs={
            "net_arch": [32, 32] if config.quick else [256, 256],
            "activation_fn": torch.nn.SiLU,  # LeRobot's MLP activation
        },
    )
    model.set_logger(sb3.common.logger.Logger(None, []))  # no log directory (see run_sb3)
    online = model.replay_buffer
    online.offline = offline = sb3.common.buffers.ReplayBuffer(
        config.budget_steps + len(shown), model.observation_space, model.action_space, "cpu"
    )
    for t in traces:
        seen = [steps_of.of(f) for f in t.frames]
        for i, action in enumerate(t.actions):
            reward, ends = task.task_reward(t.frames[i], t.frames[i + 1])
            # The goal ends an episode with a reward; a drop ends one with a penalty.
            reached, last = ends and reward > 0, i == len(t.actions) - 1
            steps_of.add(offline, seen[i], seen[i + 1], action, reached, ends, last)

    pairs = int(offline.size())

    def act(vector: np.ndarray) -> np.ndarray:
        return np.asarray(model.predict(steps_of.standard(vector), deterministic=True)[0])

    env, test_env = make_env(task, config.env), make_env(task, config.env)
    seeds = held_out_seeds(config, rep)
    rng = np.random.default_rng(seed)
    targets = set(checkpoint_steps(config.budget_steps, 50 if config.quick else 250))
    starts = 20 if config.quick else HIL_SERL_LEARNING_STARTS
    robot_time, steps, episode, driven, takeover = on_robot_clock(demo_time), 0, 0, 0, 0
    succeeded = 0  # training episodes that reached the goal, the operator's help included
    state = RunState(recorder.state_dir, "hil-serl")
    saved = state.load()
    if saved is None:
        recorder.restart()  # nothing to go on from: the run starts again
    else:
        _restore_sac(model, online, offline, saved)
        rng.bit_generator.state = saved["rng"]
        steps, robot_time = int(saved["steps"]), float(saved["robot_time"])
        episode, driven, succeeded = saved["episode"], saved["driven"], saved["succeeded"]
        recorder.go_on_from(steps, saved["clock"])  # later checkpoints again, identically
    saved_at, every = steps, 50 if config.quick else STATE_EVERY

    def begin() -> tuple[Any, np.ndarray]:  # a new training episode's first frame, as seen
        first = task.frame(env.reset(seed=int(rng.integers(2**31)))[0], 0.0)
        return first, steps_of.of(first)

    frame: Any = None
    while steps < config.budget_steps:
        if frame is None:
            frame, seen = begin()
        action = model.predict(seen, deterministic=False)[0]
        wrong = task.abstract_action(frame, action) not in task.acceptable(frame)
        if takeover == 0 and wrong and rng.random() < takeover_chance(episode):
            takeover = HIL_SERL_TAKEOVER
        operated = takeover > 0
        if operated:
            action = task.instantiate(task.expert(frame), frame, rng)
            takeover, driven = takeover - 1, driven + 1
        o, _, terminated, truncated, info = env.step(np.asarray(action, np.float32))
        frame, success = task.frame(o, 0.0), bool(info.get("is_success"))
        after = steps_of.of(frame)
        for buffer in (online, offline) if operated else (online,):
            steps_of.add(buffer, seen, after, action, success, terminated, truncated)
        seen = after
        steps += 1
        if steps >= starts:
            model.train(gradient_steps=HIL_SERL_UTD, batch_size=model.batch_size)
        this_episode = on_robot_clock(float(info.get("robot_time", 0.0)))
        ended = terminated or truncated
        if ended:
            succeeded += success
            episode += 1
            robot_time += this_episode
            this_episode, takeover, frame = 0.0, 0, None
        if steps in targets:
            recorder.record(
                steps,
                robot_time + this_episode,
                robot_success(act, task, test_env, seeds),
                episodes=episode,
                training_successes=succeeded,
                gradient_steps=int(model._n_updates),
                operator_steps=driven,
                demonstration_pairs=pairs,
                offline_transitions=int(offline.size()),
                demo_time=demo_time,  # the simulator's clock; robot_time has it on the robot's
            )
        if ended and steps - saved_at >= every:  # after the checkpoint, which the save then holds
            state.save(
                **_sac_state(model, online, offline),
                rng=rng.bit_generator.state,
                steps=steps,
                robot_time=robot_time,
                episode=episode,
                driven=driven,
                succeeded=succeeded,
                clock=recorder.clock(),
            )
            saved_at = steps
    env.close()
    test_env.close()


# --------------------------------------------------------------------------- teachrl


def teachrl_checkpoints(config: PeersConfig) -> list[int]:
    """Episode counts at which teachrl is tested."""
    if config.quick:
        return sorted({1, min(2, config.teachrl_episodes)})
    points = [k for k in TEACHRL_CHECKPOINTS if k < config.teachrl_episodes]
    return [*points, config.teachrl_episodes]


def robot_time_of(record: RepetitionRecord) -> float:
    """The robot time a paper repetition cost: its demonstrations, on the robot clock
    (:func:`on_robot_clock`: ``record.demo_time`` is at the simulator's speed), and
    its real episodes (the paper experiment's one robot clock: ``robot_time`` of every episode,
    the robot's waits for its teacher included). Simulated practice runs on another machine and
    is reported beside it, not in it, as the peers' training is."""
    return on_robot_clock(record.demo_time) + sum(e.robot_time for e in record.episodes)


def run_teachrl(config: PeersConfig, method: Method, rep: int) -> None:
    """teachrl under a paper condition: one paper repetition per checkpoint length."""
    from teachrl.experiments.paper import PaperConfig, run_repetition

    recorder = Recorder(config, method.name, rep)
    for episodes in teachrl_checkpoints(config)[len(recorder.done) :]:
        paper = PaperConfig(
            env=config.env,
            reps=rep + 1,
            seed=config.seed,
            conditions=(method.algorithm,),
            episodes=episodes,
            demos=config.demos,
            test_episodes=config.test_episodes,
            workers=1,
            # The peers compare final policies only: the snapshots' scoring is not needed.
            snapshot_every=max(episodes, 1),
            snapshot_tasks=1,
        )
        record = run_repetition(paper, method.algorithm, rep)
        recorder.record(
            sum(e.steps for e in record.episodes),
            robot_time_of(record),
            record.test.success,
            episodes=episodes,
            demo_time=record.demo_time,  # the simulator's clock; robot_time has it on the robot's
            simulation_time=record.simulation_time,
            simulation_wall=record.simulation_wall,
        )


RUNNERS: dict[str, Callable[[PeersConfig, Method, int], None]] = {
    "sb3": run_sb3,
    "bc": run_cloning,
    "dagger": run_cloning,
    "hil-serl": run_hil_serl,
    "teachrl": run_teachrl,
}


def run_job(config: PeersConfig, method: str, rep: int) -> tuple[str, int]:
    """Run (or resume) one method's repetition to the end of its checkpoints."""
    m = METHODS[method]
    RUNNERS[m.kind](config, m, rep)
    return method, rep


# --------------------------------------------------------------------------- the experiment


def prepare(config: PeersConfig) -> None:
    """Check the extras and record (or compare) the experiment's settings in its directory."""
    if any(METHODS[m].kind != "teachrl" for m in config.methods):
        for module in ("torch", "stable_baselines3", "sb3_contrib", "yaml"):
            require(module, "peers")
        check_device(config.device)
        benchmark = benchmark_of(config)
        zoo_entry("tqc", benchmark.zoo_id)
    from teachrl.experiments.runner import check_experiment, check_out

    check_out(config.out)

    # The paper experiment's check: it needs only ``out`` and ``identity()``.
    # A larger budget keeps every checkpoint at doubling steps measured so far and adds later
    # ones: TQC and SAC continue from their saved state (grow_buffer), teachrl and BC do not
    # depend on it, and DAgger and HIL-SERL go on from their last save before the old budget.
    check_experiment(config, raisable=("budget_steps",))  # type: ignore[arg-type]


def check_device(device: str) -> None:
    """Refuse a ``--device`` torch has none of here (Stable-Baselines3 would run on the CPU
    without a word, and the report would not say so)."""
    torch: Any = require("torch", "peers")
    if device.startswith("cuda"):
        count = torch.cuda.device_count() if torch.cuda.is_available() else 0
        index = int(device.partition(":")[2] or 0)
        if index >= count:
            raise UserError(
                f"--device {device}: torch sees {count} CUDA device(s) here; use --device cpu"
            )
    if device == "mps" and not torch.backends.mps.is_available():
        raise UserError("--device mps: torch sees no MPS device here; use --device cpu")


JOB_ORDER = ("tqc-her", "hd-s-rl-fb", "bc", "hd-rl", "dagger", "hil-serl", "sac-her")
"""The order jobs are started in: TQC+HER (the long one the targets are on) first, the shorter
ones on the other worker, those the targets name first, then SAC+HER, so a run stopped at a
deadline has what the targets need."""


def jobs_of(config: PeersConfig) -> list[tuple[str, int]]:
    """Every (method, rep), repetition by repetition, in :data:`JOB_ORDER`."""
    order = sorted(config.methods, key=JOB_ORDER.index)
    return [(m, rep) for rep in range(config.reps) for m in order]


def run_jobs(config: PeersConfig) -> Iterator[tuple[str, int]]:
    """Run every job on ``config.workers`` spawned processes; yield each as it finishes."""
    from teachrl.experiments.backends import in_processes

    jobs = jobs_of(config)
    if config.workers == 1 or len(jobs) == 1:
        for method, rep in jobs:
            yield run_job(config, method, rep)
        return
    calls = [(config, method, rep) for method, rep in jobs]
    for _, done in in_processes(run_job, calls, config.workers, lambda _: "a peers worker died"):
        yield done


def run_peers(
    config: PeersConfig, on_job: Callable[[int, int, str, int], None] | None = None
) -> dict[str, Any]:
    """Run (or resume) the whole comparison and write its report; return ``results.json``.
    ``on_job(done, total, method, rep)`` is called as each job finishes (a progress bar)."""
    prepare(config)
    total = len(jobs_of(config))
    for done, (method, rep) in enumerate(run_jobs(config), 1):
        if on_job is not None:
            on_job(done, total, method, rep)
    return write_report(config)


# --------------------------------------------------------------------------- the report


def first_reaching(points: Sequence[dict[str, Any]], level: float) -> dict[str, Any] | None:
    """The first checkpoint from which every later one is at or above ``level`` success: the
    experiment's convergence (:func:`teachrl.experiments.metrics.policy_convergence`) on a
    method's curve, so that a method that touches 95% once and falls back has not reached it."""
    reached = policy_convergence([float(p["success"]) for p in points], level)
    return points[reached] if reached is not None else None


def summarize(config: PeersConfig) -> dict[str, Any]:
    """``results.json``: every method's checkpoints (mean over repetitions) and its milestones."""
    methods: dict[str, Any] = {}
    for name in config.methods:
        runs = [load_checkpoints(run_dir(config.out, name, rep)) for rep in range(config.reps)]
        runs = [r for r in runs if r]
        if not runs:
            continue
        n = min(len(r) for r in runs)  # checkpoints every repetition has reached
        curve = [
            {
                **{
                    key: float(np.mean([r[i][key] for r in runs]))
                    for key in ("steps", "robot_time", "success", "wall_time", "cpu_time")
                },
                # The spread over repetitions, which a mean of a few seeds hides.
                "success_low": float(min(r[i]["success"] for r in runs)),
                "success_high": float(max(r[i]["success"] for r in runs)),
            }
            for i in range(n)
        ]
        last = curve[-1]
        entry: dict[str, Any] = {
            "label": METHODS[name].label,
            "repetitions": len(runs),
            "curve": curve,
            "final": last,
            "wall_time": float(sum(r[-1]["wall_time"] for r in runs)),
            "cpu_time": float(sum(r[-1]["cpu_time"] for r in runs)),
        }
        for level in (0.5, 0.95):
            hit = first_reaching(curve, level)
            entry[f"to_{round(level * 100)}"] = (
                {"steps": hit["steps"], "robot_time": hit["robot_time"]} if hit else None
            )
        methods[name] = entry
    return {"config": config.identity(), "methods": methods, "targets": targets(methods)}


def success_at(curve: Sequence[dict[str, Any]], robot_time: float) -> float | None:
    """Success of the last checkpoint at or before ``robot_time`` (None: none so early)."""
    before = [p for p in curve if p["robot_time"] <= robot_time + 1e-9]
    return before[-1]["success"] if before else None


def targets(methods: dict[str, Any]) -> dict[str, Any]:
    """The issue's targets: teachrl's full system against TQC+HER at 95%, and BC, DAgger and
    HIL-SERL at teachrl's robot time."""
    out: dict[str, Any] = {}
    full, tqc = methods.get("hd-s-rl-fb"), methods.get("tqc-her")
    if full and full["to_95"]:
        t = full["to_95"]["robot_time"]
        out["teachrl_robot_time_to_95"] = t
        if tqc:
            if tqc["to_95"]:
                ratio = tqc["to_95"]["robot_time"] / t
                out["tqc_over_teachrl"] = ratio
                out["met"] = ratio >= 100
            else:
                reached = tqc["final"]["robot_time"]
                out["tqc_robot_time_reached"] = reached
                out["tqc_success_at_end"] = tqc["final"]["success"]
                # Read where TQC had at least 100x teachrl's robot time, not before it.
                after = [p for p in tqc["curve"] if p["robot_time"] >= 100 * t - 1e-9]
                out["tqc_success_at_100x"] = after[0]["success"] if after else None
                if out["tqc_success_at_100x"] is not None:
                    out["met"] = out["tqc_success_at_100x"] < 0.95
                else:
                    out["met"] = None  # the budget did not reach 100x teachrl's robot time
        for name in ("bc", "dagger", "hil-serl"):
            if name in methods:
                out[f"{name}_success_at_teachrl_95"] = success_at(methods[name]["curve"], t)
    return out


def _time(seconds: float) -> str:
    return f"{seconds:,.1f} s" if seconds < 3600 else f"{seconds / 3600:,.2f} h"


def table_md(results: dict[str, Any]) -> str:
    """The milestones table (Markdown)."""
    rows = [
        "| method | repetitions | robot time to 50% | steps to 50% | robot time to 95% "
        "| steps to 95% | last checkpoint (steps, robot time, success: mean, lowest–highest) "
        "| wall time | CPU time |",
        "|---|---:|---:|---:|---:|---:|---|---:|---:|",
    ]
    for entry in results["methods"].values():
        last = entry["final"]
        cells = []
        for level in ("to_50", "to_95"):
            hit = entry[level]
            if hit:
                cells += [_time(hit["robot_time"]), f"{hit['steps']:,.0f}"]
            else:
                within = f"within {last['steps']:,.0f} steps" if last["steps"] else "(offline)"
                cells += [f"not reached {within}", "–"]
        success = f"{last['success']:.0%}"
        if entry["repetitions"] > 1:
            success += f" ({last['success_low']:.0%}–{last['success_high']:.0%})"
        rows.append(
            f"| {entry['label']} | {entry['repetitions']} | {' | '.join(cells)} | "
            f"{last['steps']:,.0f}, {_time(last['robot_time'])}, {success} | "
            f"{_time(entry['wall_time'])} | {_time(entry['cpu_time'])} |"
        )
    return "\n".join(rows)


def targets_md(results: dict[str, Any]) -> str:
    """The targets in words."""
    t = results["targets"]
    if "teachrl_robot_time_to_95" not in t:
        return "- teachrl HD + S + RL + FB has not reached 95% yet: no target can be judged."
    base = t["teachrl_robot_time_to_95"]
    lines = [f"- teachrl HD + S + RL + FB reaches 95% at {_time(base)} of robot time."]
    if "tqc_over_teachrl" in t:
        verdict = "met" if t["met"] else "NOT met"
        lines.append(f"- TQC + HER reaches 95% with x{t['tqc_over_teachrl']:.0f} that: {verdict}.")
    elif "tqc_robot_time_reached" in t:
        reached = t["tqc_robot_time_reached"]
        if t.get("tqc_success_at_100x") is not None:
            verdict = "met" if t["met"] else "NOT met"
            lines.append(
                f"- TQC + HER at 100x that ({_time(100 * base)}): "
                f"{t['tqc_success_at_100x']:.0%} success: {verdict}."
            )
        else:
            lines.append(
                f"- TQC + HER did not reach 95% within its budget ({_time(reached)} of robot "
                f"time, x{reached / base:.1f} teachrl's; {t['tqc_success_at_end']:.0%} success "
                "there): the budget does not reach 100x, so the target is not judged here."
            )
    for name, label in (("bc", "BC"), ("dagger", "DAgger"), ("hil-serl", "HIL-SERL")):
        key = f"{name}_success_at_teachrl_95"
        if key in t:
            value = t[key]
            shown = "no checkpoint that early" if value is None else f"{value:.0%} success"
            lines.append(f"- {label} at teachrl's robot time to 95%: {shown}.")
    return "\n".join(lines)


def plot(results: dict[str, Any], path: Path) -> None:
    """Success against robot time (log scale), one line per method."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FuncFormatter, LogFormatter

    fig, ax = plt.subplots(figsize=(8, 4.5))
    for entry in results["methods"].values():
        curve = entry["curve"]
        times = [max(p["robot_time"], 0.1) for p in curve]
        reps = entry["repetitions"]
        (line,) = ax.plot(
            times,
            [100 * p["success"] for p in curve],
            marker="o",
            markersize=3,
            label=entry["label"] + (f" (mean of {reps})" if reps > 1 else ""),
        )
        if reps > 1:  # the band from the lowest repetition to the highest
            low, high = ([100 * p[k] for p in curve] for k in ("success_low", "success_high"))
            ax.fill_between(times, low, high, color=line.get_color(), alpha=0.15, lw=0)
    ax.set_xscale("log")
    ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    ax.xaxis.set_minor_formatter(LogFormatter(labelOnlyBase=False))  # plain numbers, when few
    ax.set_xlabel("robot time (s, log scale)")
    ax.set_ylabel("success on held-out tasks (%)")
    ax.set_ylim(-2, 102)
    ax.axhline(95, color="grey", lw=0.8, ls="--")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    ax.set_title("teachrl and its peers on Fetch pick-and-place")
    fig.tight_layout()
    data = io.BytesIO()
    fig.savefig(data, format="png", dpi=110)
    plt.close(fig)
    write_bytes_atomic(path, data.getvalue())


def reported(config: PeersConfig) -> PeersConfig:
    """``config`` widened to every method and repetition with checkpoints in its directory:
    ``--methods`` chooses which jobs run (giving TQC more steps session after session), and the
    report still covers all the finished work, not only the methods of the last session."""
    found: set[str] = set()
    reps = config.reps
    for directory in (config.out / "checkpoints").glob("*-*"):
        name, _, index = directory.name.rpartition("-")
        if name in METHODS and index.isdigit() and any(directory.glob("[0-9]*.json")):
            found.add(name)
            reps = max(reps, int(index) + 1)
    methods = tuple(m for m in METHODS if m in config.methods or m in found)
    return dataclasses.replace(config, methods=methods, reps=reps)


def write_report(config: PeersConfig) -> dict[str, Any]:
    """Rewrite ``results.json``, ``figure.png`` and ``report.md`` from the checkpoint files
    (of every method found there: :func:`reported`)."""
    config = reported(config)
    results = summarize(config)
    write_json_atomic(config.out / "results.json", results)
    if results["methods"]:
        plot(results, config.out / "figure.png")
    text = "\n\n".join(
        [
            "# teachrl and its peers on Fetch pick-and-place",
            f"Seed {config.seed}, up to {config.reps} repetition(s) per method (the table "
            f"says how many each had), {config.test_episodes} held-out "
            f"tasks per checkpoint, budget {config.budget_steps:,} steps per RL peer"
            + (" (--quick: not results)" if config.quick else "")
            + ".",
            "![success against robot time](figure.png)",
            table_md(results),
            "## Targets",
            targets_md(results),
        ]
    )
    write_text_atomic(config.out / "report.md", text)
    return results
