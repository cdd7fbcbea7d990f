"""``teachrl learn``, ``teachrl evaluate`` and ``teachrl run``: learn a policy, score it.

Each command builds a config (:class:`~teachrl.session.training.LearnConfig`,
:class:`~teachrl.session.evaluation.EvaluateConfig`), calls the plain function that does the work
(:func:`~teachrl.session.training.learn`, :func:`~teachrl.session.evaluation.evaluate`) and only
adds what a terminal needs: progress bars, a summary, files.
"""

from __future__ import annotations

import dataclasses
import json
from collections import deque
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.table import Table

from teachrl.cli import app, interrupted, user_errors
from teachrl.cli.output import table_console
from teachrl.cli.progress import progress_bar
from teachrl.cli.tasks import (
    AskOption,
    CommandMarginOption,
    EnvOption,
    RoomsOption,
    TaskOption,
    task_and_env,
    task_options,
)
from teachrl.cli.validate import (
    AT_LEAST_ONE_EPISODE,
    check_output_file,
    check_policy_out,
    config_error,
    hold_output,
    parse_options,
    ranges,
    record_store,
    require_terminal,
    typed,
)
from teachrl.core.rq import RQConfig, RQLearner
from teachrl.errors import UserError
from teachrl.experiments.metrics import (
    demonstrations_on_robot_clock,
    moving_success,
    on_robot_clock,
)
from teachrl.session.conditions import CONDITIONS, get_condition, make_learner, policy_learner
from teachrl.session.evaluation import EvaluateConfig, Evaluation, evaluate
from teachrl.session.loop import LEARNING_LOOP, EpisodeReport, LoopConfig
from teachrl.session.training import (
    LearnConfig,
    LearnResult,
    first_practice,
    learn,
    run_teacher,
)
from teachrl.stopping import stops_held
from teachrl.storage.policies import (
    load_policy_file,
    read_policy_document,
    save_policy,
    unfinished_run,
)
from teachrl.tasks import get_task, option_files, plain_options

SUCCESS_WINDOW = 20
"""Episodes in the moving success rate shown while learning."""


class MovingSuccess:
    """The training episodes' moving success for a progress bar: the metrics' definition
    (:func:`teachrl.experiments.metrics.moving_success`), kept as episodes come."""

    def __init__(self, window: int = SUCCESS_WINDOW) -> None:
        self.window = window
        self._recent: deque[bool] = deque(maxlen=window)

    def add(self, success: bool) -> float:
        """Record one episode; return the current rate."""
        self._recent.append(success)
        return self.rate

    @property
    def rate(self) -> float:
        """The current rate (0 before any episode)."""
        return moving_success(list(self._recent), self.window)[-1] if self._recent else 0.0

    @property
    def label(self) -> str:
        """The rate as the progress bar shows it, over the episodes it is taken over."""
        return f"success {self.rate:.0%} (last {len(self._recent)})"


def open_recorder(record: bool, store: Path | None, meta: dict[str, Any]) -> Any | None:
    """The session recorder (None when not recording).

    Sessions are recorded by default, to ``store`` or else to the session store's default place
    (:func:`teachrl.storage.sessions.default_store`).

    """
    if not record:
        return None
    from teachrl.storage.sessions import SessionRecorder

    return SessionRecorder(store, meta)


def learn_with_progress(
    config: LearnConfig,
    console: Console,
    record: bool = False,
    store: Path | None = None,
    learner: RQLearner | None = None,
    after_episode: Callable[[EpisodeReport], None] | None = None,
    on_begin: Callable[[LearnResult], None] | None = None,
) -> LearnResult:
    """:func:`learn` with a progress bar on ``console``, recording the session if ``record``
    (to ``store``, or the default session store), training ``learner`` when given and calling
    ``after_episode`` once each episode is recorded (checkpoints); ``on_begin`` as
    :func:`learn`'s."""
    moving = MovingSuccess()
    # The loop as it ran: on the robot it moves at the teaching speed (learn() sets it).
    ran = dataclasses.replace(
        config, loop=dataclasses.replace(config.loop, speed=config.teaching_speed)
    )
    meta = {"command": "learn", **_jsonable(dataclasses.asdict(ran))}
    recorder = open_recorder(record, store, meta)
    finished = False
    first = first_practice(config, get_task(config.task, **config.task_options))
    if first and console.is_terminal and (learner is None or not len(learner.table)):
        # Like the progress bar, for a person watching: a log keeps its one-line messages.
        console.print(f"practising {first:g} s in the simulator before the first episode")
    try:
        with progress_bar(console, config.episodes, f"learning ({config.condition})") as advance:

            def on_episode(report: EpisodeReport) -> None:
                moving.add(report.success)
                if recorder is not None:
                    recorder.on_episode(report)
                if after_episode is not None:
                    after_episode(report)
                advance(moving.label)

            result = learn(
                config,
                on_episode=on_episode,
                on_step=recorder.on_step if recorder is not None else None,
                learner=learner,
                on_begin=on_begin,
            )
            finished = True
            return result
    except BaseException as exc:  # Ctrl-C or SIGTERM: interrupted; anything else: failed
        if recorder is not None:
            recorder.close(failed=exc)
        raise
    finally:
        if recorder is not None:
            recorder.close(interrupted=not finished)


def _jsonable(value: Any) -> Any:
    return json.loads(json.dumps(value, default=str))


@dataclasses.dataclass
class RunTotals:
    """What a ``learn`` run has done over all its invocations (an interrupted run resumed
    counts the episodes before the interrupt too): kept in its checkpoints as ``so_far``."""

    demonstrations: int = 0
    demo_time: float = 0.0
    """The demonstrations' motion (their own timestamps)."""
    demo_robot_time: float = 0.0
    """The demonstrations on the robot clock (:func:`demonstrations_on_robot_clock`)."""
    episodes: int = 0
    robot_time: float = 0.0
    recent: list[bool] = dataclasses.field(default_factory=list)
    """The last :data:`SUCCESS_WINDOW` episodes' successes."""
    simulation_episodes: int = 0
    simulation_time: float = 0.0

    @classmethod
    def from_meta(cls, meta: dict[str, Any]) -> RunTotals:
        """The totals a checkpoint kept (none from an older teachrl's: counted from 0)."""
        stored = meta.get("so_far")
        if not isinstance(stored, dict):
            return cls()
        if "demo_robot_time" not in stored and "demo_time" in stored:  # an older teachrl's
            stored = {**stored, "demo_robot_time": on_robot_clock(float(stored["demo_time"]))}
        try:
            totals = cls(**{f.name: stored[f.name] for f in dataclasses.fields(cls)})
            totals.recent = [bool(v) for v in totals.recent][-SUCCESS_WINDOW:]
            return totals
        except (KeyError, TypeError, ValueError):
            return cls()

    def plus(self, result: LearnResult) -> RunTotals:
        """These totals and what ``result`` (this invocation, so far) added."""
        return RunTotals(
            self.demonstrations + len(result.demonstrations),
            self.demo_time + result.demo_time,
            self.demo_robot_time + demonstrations_on_robot_clock(result.demonstrations),
            self.episodes + len(result.episodes),
            self.robot_time + sum(r.robot_time for r in result.episodes),
            [*self.recent, *(r.success for r in result.episodes)][-SUCCESS_WINDOW:],
            self.simulation_episodes + result.simulation_episodes,
            self.simulation_time + result.simulation_time,
        )

    @property
    def success(self) -> float:
        """The moving success over the last episodes (0 before any)."""
        moving = MovingSuccess()
        for success in self.recent:
            moving.add(success)
        return moving.rate


def summary_table(result: LearnResult, totals: RunTotals) -> Table:
    """The summary of a learning run: ``totals`` over the whole run, what ran before a resume
    included; the wall time and the table are this invocation's."""
    table = Table(
        title=f"learned {result.task.name} under {result.condition.label}", show_header=False
    )
    table.add_column("")
    table.add_column("", justify="right")
    # Both on the one robot clock: a demonstration moves the robot at the teaching speed too,
    # and a person's by keys holds it while they decide.
    shown = totals.demo_robot_time
    table.add_row("demonstrations", f"{totals.demonstrations} ({shown:.1f} s of robot time)")
    table.add_row("episodes on the robot", str(totals.episodes))
    table.add_row(f"success, last {len(totals.recent)}", f"{totals.success:.0%}")
    table.add_row("robot time, episodes", f"{totals.robot_time:.1f} s")
    if totals.simulation_episodes:
        table.add_row(
            "simulated practice",
            f"{totals.simulation_episodes} episodes, {totals.simulation_time:.1f} s",
        )
    table.add_row("r-states learned", str(len(result.learner.table)))
    resumed = totals.episodes > len(result.episodes)
    table.add_row(
        "wall time" + (" (since the resume)" if resumed else ""), f"{result.wall_time:.1f} s"
    )
    return table


def policy_meta(config: LearnConfig, totals: RunTotals) -> dict[str, Any]:
    """What a saved policy records about how it was learned (``totals``: the whole run)."""
    return {
        "condition": config.condition,
        "env": config.env,
        "seed": config.seed,
        "episodes": config.episodes,
        "demonstrations": totals.demonstrations,
        "demos_from": str(config.demos_from) if config.demos_from else None,
        "teacher": config.teacher,
        "task_options": config.task_options,
        "final_success": totals.success,
        "robot_time": totals.robot_time,
        **how_it_learns(config),
    }


def how_it_learns(config: LearnConfig) -> dict[str, Any]:
    """How a run learns beyond its condition: what makes two policies comparable, and what a
    resumed run must keep."""
    return {
        "blend": config.rq.blend,
        "ask": config.loop.ask,
        "command_margin": config.loop.command_margin,
    }


CHECKPOINT_EVERY = 10
"""Episodes between two saves of the policy learned so far (``learn --checkpoint-every``)."""


REQUIRED_SETTINGS = ("condition", "env", "seed")
"""Settings every checkpoint holds; the others of :func:`resumed_settings` an older teachrl's
checkpoint may lack, and are then not compared."""


def resumed_settings(config: LearnConfig) -> dict[str, Any]:
    """What a checkpoint keeps of how the rest of its run must learn, as JSON gives it back:
    ``learn --resume`` refuses to go on with others. The teacher is the one the run has (the
    condition's default included), with every option resolved, so that ``max-answer=4`` and
    ``max_answer=4``, or a default given, are the same."""
    from teachrl.teachers.simulated import resolved_options

    teacher = run_teacher(config)
    options: dict[str, Any] = dict(config.teacher_options)
    if teacher == "simulated":
        options = resolved_options(options)
    settings = {
        **{key: getattr(config, key) for key in REQUIRED_SETTINGS},
        "teacher": teacher,
        "teacher_settings": options,
        "simulation_seconds": config.simulation_seconds,
        **how_it_learns(config),
        "task_options": config.task_options,
        "task_files": option_files(config.task_options),  # a room file edited is another task
    }
    return dict(json.loads(json.dumps(settings, default=str)))


class Checkpoints:
    """The policy learned so far, kept in the ``--out`` file while ``learn`` runs: every
    ``every`` episodes and on an interrupt, marked ``complete: false`` with the episodes done,
    so ``learn --resume`` continues from it.

    Args:
        out: the policy file.
        config: the whole run's config (its ``episodes`` is the total, resumed or not).
        learner: the learner being trained.
        every: episodes between saves.
        done: episodes already done before this invocation (resumed).
        before: what those episodes, and the demonstrations before them, added up to.
    """

    def __init__(
        self,
        out: Path,
        config: LearnConfig,
        learner: RQLearner,
        every: int,
        done: int = 0,
        before: RunTotals | None = None,
    ) -> None:
        self.out, self.config, self.learner, self.every = out, config, learner, every
        self.done = done
        self.saved_at = done
        self.before = before or RunTotals()
        """What the run did before this invocation (resumed)."""
        self.result: LearnResult | None = None
        self.counted: list[EpisodeReport] = []
        """This invocation's episodes done (one stopped in its practice is in the result's
        episodes, not here)."""
        self.task = get_task(config.task, **config.task_options)
        self.settings = resumed_settings(config)

    def begin(self, result: LearnResult) -> None:
        """The run's result, which fills as it goes (``learn``'s ``on_begin``)."""
        self.result = result

    def after_episode(self, report: EpisodeReport) -> None:
        """Count the episode; save when the period is reached."""
        self.done += 1
        self.counted.append(report)
        if self.done - self.saved_at >= self.every:
            with stops_held():  # a stop during the save acts after it, on a whole file
                self.save()

    def save(self) -> Path:
        """Write the policy so far (atomically) and return its path."""
        so_far = self.before
        if self.result is not None:
            so_far = self.before.plus(dataclasses.replace(self.result, episodes=self.counted))
        meta = {
            "episodes": self.config.episodes,
            "episodes_done": self.done,
            "complete": False,
            **self.settings,
            "so_far": dataclasses.asdict(so_far),
        }
        self.saved_at = self.done
        return save_policy(self.out, self.learner.table, self.task, meta)


def check_teacher(config: LearnConfig) -> None:
    """Build the run's teacher once, so a bad ``--teacher-option`` (a vocabulary file that does
    not load, an unknown key) is refused before any demonstration is made."""
    import numpy as np

    from teachrl.teachers import make_teacher

    name = run_teacher(config)
    if name is None and config.teacher_options:  # given for nothing: a mistaken condition?
        fed = ", ".join(c for c, condition in CONDITIONS.items() if condition.feedback)
        raise UserError(
            f"--teacher-option: condition {config.condition} has no teacher; drop it, or "
            f"choose a condition with feedback ({fed}) or a --teacher"
        )
    if name is not None and name != "keyboard":  # the keyboard needs the terminal: not now
        make_teacher(
            name,
            get_task(config.task, **config.task_options),
            np.random.default_rng(0),
            config.teacher_options,
        )


def _stored(out: Path, key: str) -> Any:
    """The ``key`` of the policy file ``out``'s document, or None when there is none to read
    (loading the policy itself then says what is wrong with the file)."""
    try:
        return read_policy_document(out).get(key)
    except UserError:
        return None


def stored_meta(out: Path) -> dict[str, Any]:
    """The meta of the policy file ``out`` ({} when there is none to read)."""
    meta = _stored(out, "meta")
    return meta if isinstance(meta, dict) else {}


def stored_task(out: Path) -> str | None:
    """The task the policy file ``out`` names (None when there is none to read)."""
    task = _stored(out, "task")
    return task if isinstance(task, str) else None


def refuse_unfinished(
    out: Path, way_on: str = "add --resume to continue it", meta: dict[str, Any] | None = None
) -> None:
    """Refuse to start a run (or to teach) over the checkpoint of an interrupted ``learn``:
    forgetting ``--resume`` would throw its episodes away. A file that is not a checkpoint is
    overwritten as before. ``meta``: the file's, when the caller has read it already.

    Raises:
        UserError: naming the episodes done and the two ways on.
    """
    meta = stored_meta(out) if meta is None else meta
    if (run := unfinished_run(meta)) is not None:
        raise UserError(f"{out} holds {run}: {way_on}, or remove the file to start again")


def refuse_taught(out: Path, meta: dict[str, Any] | None = None) -> None:
    """Refuse to write a learned policy over one a person taught (``teach``, the console): it
    holds their time, where a learned one is made again by its command. A learned policy is
    overwritten as before. ``meta``: the file's, when the caller has read it already.

    Raises:
        UserError: naming the file and the ways on.
    """
    meta = stored_meta(out) if meta is None else meta
    if meta.get("condition") == "teach" or meta.get("taught_from") == "teachrl console":
        raise UserError(
            f"{out} holds a policy a person taught ({meta.get('episodes', '?')} episodes): "
            "give another --out, or remove the file to learn over it"
        )


def setting_difference(key: str, was: Any, now: Any) -> str:
    """How a resumed run's setting differs from its checkpoint's, as the user would type it."""
    if key == "task_files":  # the file named is the same, what it holds is not
        was, now = was or {}, now or {}
        changed = sorted(k for k in set(was) | set(now) if was.get(k) != now.get(k))
        return f"another --{'/--'.join(changed)} file: it has been edited since"
    flag = {"teacher_settings": "--teacher-option", "task_options": "--rooms"}.get(
        key, "--" + key.replace("_", "-")
    )
    if flag == "--rooms":  # the task's one option: its value is what was typed
        was, now = (d.get("rooms") if isinstance(d, dict) else d for d in (was, now))
        return f"--rooms {was or '(the default)'}, not {now or '(the default)'}"
    if isinstance(was, dict) and isinstance(now, dict):
        keys = sorted(k for k in set(was) | set(now) if was.get(k) != now.get(k))
        return ", ".join(f"{flag} {k}={was.get(k)}, not {k}={now.get(k)}" for k in keys)
    return f"{flag} {was}, not {now}"


def resume_point(out: Path, config: LearnConfig) -> tuple[RQLearner, int, RunTotals]:
    """The learner, episodes done and totals so far of the checkpoint in ``out``
    (``learn --resume``).

    Raises:
        UserError: no checkpoint there, one of another run (condition, env, seed), or a
            finished one.
    """
    from teachrl.storage.policies import load_policy

    if not out.exists():
        raise UserError(f"--resume: {out} does not exist; run learn without --resume first")
    table, meta = load_policy(out, get_task(config.task, **config.task_options))
    if meta.get("complete", True) is not False:
        raise UserError(f"--resume: {out} holds a finished policy; nothing to resume")
    settings = resumed_settings(config)
    stored = dict(meta)
    if "teacher" in stored:  # older checkpoints kept --teacher as given: None for the default
        stored["teacher"] = stored["teacher"] or settings["teacher"]
    # A checkpoint from before learn took the experiment's loop learned with the paper's.
    paper = LoopConfig()
    stored.setdefault("ask", paper.ask)
    stored.setdefault("command_margin", paper.command_margin)
    if "task_options" in stored:  # --rooms plain is the run without --rooms
        stored["task_options"] = plain_options(config.task, stored["task_options"])
        settings["task_options"] = plain_options(config.task, settings["task_options"])
    for key, value in settings.items():
        if key in REQUIRED_SETTINGS and key not in stored:  # a hand-edited or foreign file
            raise UserError(
                f"--resume: {out} does not say what --{key.replace('_', '-')} it was learned "
                "with; run learn again without --resume"
            )
        if key in stored and stored[key] != value:
            raise UserError(
                f"--resume: {out} was learned with {setting_difference(key, stored[key], value)}; "
                "resume with the same options"
            )
    done = meta.get("episodes_done")
    if not isinstance(done, int) or isinstance(done, bool) or done < 0:
        raise UserError(f"--resume: {out} has no valid episodes_done; run learn again")
    if done >= config.episodes:
        raise UserError(
            f"--resume: {out} already has {done} of --episodes {config.episodes}; "
            "give more --episodes"
        )
    kind = get_condition(config.condition).learner
    return make_learner(kind, config.rq, table), done, RunTotals.from_meta(meta)


# Flag values are checked by the configs, not by click, so that every bad value a user can type
# reads the same way: one line "error: ..." and exit code 2.
def make_learn_config(**fields: Any) -> LearnConfig:
    """A :class:`LearnConfig`, with its validation errors as user errors."""
    try:
        return LearnConfig(**fields)
    except ValueError as exc:
        raise config_error(exc, fields) from None


def refuse_unused(flag: str, condition: str, uses: str) -> None:
    """Refuse ``flag`` for a condition that would ignore it without a word (``uses``: what the
    flag feeds, ``simulation`` or ``demos``): most likely the user meant another condition."""
    if uses == "simulation":
        having = [c for c, cond in CONDITIONS.items() if cond.simulation]
        lacks, pronoun = "has no simulated practice", "it"
    else:
        having = [c for c, cond in CONDITIONS.items() if cond.demonstrations]
        lacks, pronoun = "learns without demonstrations", "them"
    if condition not in having:
        raise UserError(
            f"{flag}: condition {condition} {lacks}; drop it, or choose a condition with "
            f"{pronoun} ({', '.join(having)})"
        )


@app.command("learn")
@user_errors
def learn_command(
    ctx: typer.Context,
    out: Annotated[Path, typer.Option("--out", "-o", help="Where to save the policy (JSON).")],
    task: TaskOption = "pickplace",
    env: EnvOption = None,
    rooms: RoomsOption = None,
    condition: Annotated[
        str,
        typer.Option(
            help="rl, hd-rl, hd-rl-fb, hd-s-rl, hd-s-rl-fb or rl-fb (the paper's); tamer or "
            "coach (learning from the teacher's words alone, for comparison)."
        ),
    ] = "hd-rl",
    demos: Annotated[int, typer.Option(help="Scripted demonstrations.")] = 5,
    episodes: Annotated[int, typer.Option(help="Real episodes.")] = 100,
    seed: Annotated[int, typer.Option(help="Seed of everything random.")] = 0,
    demos_from: Annotated[
        Path | None, typer.Option(help="A demonstration dataset or motion-capture CSV.")
    ] = None,
    teacher: Annotated[
        str | None,
        typer.Option(
            help="Teacher for feedback: simulated or keyboard (default: simulated); to "
            "teach from a web page, run teachrl console."
        ),
    ] = None,
    teacher_option: Annotated[
        list[str] | None, typer.Option(help="A teacher setting, key=value (repeatable).")
    ] = None,
    store: Annotated[
        Path | None,
        typer.Option(help="Session store (SQLite) to record to; default: the user's store."),
    ] = None,
    no_record: Annotated[
        bool, typer.Option("--no-record", help="Do not record the session.")
    ] = False,
    simulation_seconds: Annotated[
        float, typer.Option(help="Simulated practice per episode (robot seconds).")
    ] = 4.0,
    practice_first: Annotated[
        float | None,
        typer.Option(
            help="Simulated practice before the first episode (robot s; default: the task's)."
        ),
    ] = None,
    blend: Annotated[
        bool, typer.Option("--blend", help="Blend the best moves (greedy steps).")
    ] = False,
    ask: AskOption = LEARNING_LOOP.ask,
    command_margin: CommandMarginOption = LEARNING_LOOP.command_margin,
    resume: Annotated[
        bool,
        typer.Option(
            "--resume", help="Continue the interrupted run whose policy so far is in --out."
        ),
    ] = False,
    checkpoint_every: Annotated[
        int, typer.Option(help="Save the policy so far to --out every this many episodes.")
    ] = CHECKPOINT_EVERY,
) -> None:
    """Learn a task on a robot environment and save the policy (kept as it goes: Ctrl-C or
    SIGTERM saves what was learned, and --resume continues it)."""
    _, env = task_and_env(task, env, rooms)  # fail before any demonstration is made
    try:
        loop = dataclasses.replace(LEARNING_LOOP, ask=ask, command_margin=command_margin)
    except ValueError as exc:
        raise config_error(exc, ("ask", "command_margin")) from None
    config = make_learn_config(
        task=task,
        task_options=task_options(task, rooms),
        env=env,
        condition=condition,
        demos=demos,
        demos_from=demos_from,
        episodes=episodes,
        seed=seed,
        teacher=teacher,
        teacher_options=parse_options(teacher_option),
        simulation_seconds=simulation_seconds,
        practice_first=practice_first,
        rq=dataclasses.replace(RQConfig(), blend=blend),
        loop=loop,
    )
    check_output_file(out)
    hold_output(out)  # before its contents are judged: two runs would both save there
    if config.teacher == "keyboard":
        require_terminal("learn --teacher keyboard")
    if config.teacher == "console":  # its person is on the console's page, which learn has not
        raise UserError(
            "--teacher console is taught from the web console's page, which learn does not "
            f"serve: run  teachrl console --condition {config.condition}  (it saves with --out)"
        )
    check_teacher(config)
    # options typed on the command line, which a condition may have no use for
    given = {name for name in ("demos", "simulation_seconds") if typed(ctx, name)}
    if practice_first is not None or ("simulation_seconds" in given and simulation_seconds):
        flag = "--practice-first" if practice_first is not None else "--simulation-seconds"
        refuse_unused(flag, config.condition, "simulation")
    if config.demos_from is not None or ("demos" in given and demos):
        flag = "--demos-from" if config.demos_from is not None else "--demos"
        refuse_unused(flag, config.condition, "demos")
    shown = get_condition(config.condition).demonstrations and (config.demos or config.demos_from)
    if config.episodes == 0 and not shown:
        raise UserError(  # it would save a policy with no r-state, which nothing can act on
            f"--episodes 0: condition {config.condition} has nothing to learn from before its "
            "first episode (no demonstrations); give --episodes 1 or more"
        )
    if config.demos_from is not None:
        from teachrl.storage.datasets import check_demonstrated_task

        check_demonstrated_task(config.demos_from, config.task)
    if not resume:
        check_policy_out(
            out, {"--store": record_store(store, not no_record), "--demos-from": demos_from}
        )
        stored = stored_meta(out)  # read once for both refusals
        refuse_unfinished(out, meta=stored)
        refuse_taught(out, stored)
    learner, done, before = (
        resume_point(out, config)
        if resume
        else (make_learner(get_condition(config.condition).learner, config.rq), 0, RunTotals())
    )
    checkpoints = Checkpoints(out, config, learner, checkpoint_every, done, before)
    console = Console(stderr=True)
    try:
        result = learn_with_progress(
            dataclasses.replace(config, episodes=config.episodes - done),
            console,
            record=not no_record,
            store=store,
            learner=learner,
            after_episode=checkpoints.after_episode,
            on_begin=checkpoints.begin,
        )
    except (KeyboardInterrupt, UserError) as exc:
        if checkpoints.done == done:  # nothing learned: leave --out as it was
            if isinstance(exc, UserError):
                raise
            kept = f"{out} is as it was" if out.exists() else "nothing was saved"
            interrupted(f"no episode ended, {kept}; run the same command again")
        with stops_held(then_stop=False):  # a second Ctrl-C must not cut this save short
            checkpoints.save()
        kept = (
            f"the policy after {checkpoints.done} of {config.episodes} episodes is saved to "
            f"{out}; continue with the same command and --resume"
        )
        if isinstance(exc, UserError):
            raise UserError(f"{exc}; {kept}") from None
        interrupted(kept)
    totals = before.plus(result)
    table_console().print(summary_table(result, totals))
    meta = policy_meta(config, totals)
    meta.update(episodes_done=config.episodes, complete=True)
    with stops_held(then_stop=False):  # learning is over: the whole policy is written
        path = save_policy(out, result.learner.table, result.task, meta)
    typer.echo(f"policy saved to {path}")


def evaluation_table(evaluation: Evaluation, title: str) -> Table:
    """The paper's three outcomes and the mean episode length."""
    table = Table(
        title=title, caption="robot time at full speed: a test is not slowed for a teacher"
    )
    for column in ("episodes", "success", "incomplete", "failed", "mean steps", "mean robot time"):
        table.add_column(column, justify="right")
    table.add_row(
        str(evaluation.episodes),
        f"{evaluation.success:.0%}",
        f"{evaluation.incomplete:.0%}",
        f"{evaluation.failed:.0%}",
        f"{evaluation.mean_steps:.1f}",
        f"{evaluation.mean_robot_time:.2f} s",
    )
    return table


def evaluate_with_progress(
    table: Any, task: Any, config: EvaluateConfig, console: Console, video: Path | None = None
) -> Evaluation:
    """:func:`evaluate` (or the video recorder's evaluation) with a progress bar."""
    with progress_bar(console, config.episodes, "evaluating") as advance:
        if video is None:
            wins = [0, 0]  # successes, episodes

            def on_episode(report: EpisodeReport) -> None:
                wins[0] += report.outcome == "success"
                wins[1] += 1
                advance(f"success {wins[0] / wins[1]:.0%} so far")

            return evaluate(table, task, config, on_episode=on_episode)
        from teachrl.session.video import record_evaluation

        return record_evaluation(table, task, config, video)


@app.command("evaluate")
@user_errors
@ranges(episodes=AT_LEAST_ONE_EPISODE)
def evaluate_command(
    policy: Annotated[Path, typer.Option(help="The policy file (JSON) to evaluate.")],
    task: Annotated[
        str | None, typer.Option("--task", help="The policy's task (checked against the file).")
    ] = None,
    env: EnvOption = None,
    rooms: RoomsOption = None,
    episodes: Annotated[int, typer.Option(help="Random tasks.")] = 100,
    seed: Annotated[int, typer.Option(help="Seed of the random tasks.")] = 0,
    as_json: Annotated[
        bool, typer.Option("--json", help="Print one JSON object on stdout, nothing else.")
    ] = False,
    video: Annotated[
        Path | None, typer.Option(help="Record the first episodes to this video (.mp4, .gif).")
    ] = None,
    rule_escape: Annotated[
        bool, typer.Option(help="Give up a generalized rule that gets the robot nowhere.")
    ] = EvaluateConfig.rule_escape,
    loop_escape: Annotated[
        int, typer.Option(help="Entries into one r-state before its next-best r-action (0: off).")
    ] = EvaluateConfig.loop_escape,
) -> None:
    """Evaluate a saved policy on random tasks it never saw."""
    check_output_file(video, "--video")
    loaded, table, meta = load_policy_file(policy)
    if (run := unfinished_run(meta)) is not None:  # a test of it is a test of part of a run
        typer.secho(f"note: {policy} holds {run}", err=True, fg="yellow")  # one line, unwrapped
    if task is not None and task != loaded.name:
        raise UserError(f"{policy} is a {loaded.name} policy, not {task}: drop --task or fix it")
    built, env = task_and_env(loaded.name, env, rooms)
    try:
        config = EvaluateConfig(
            env=env,
            episodes=episodes,
            seed=seed,
            env_options=task_options(loaded.name, rooms),
            rule_escape=rule_escape,
            loop_escape=loop_escape,
            learner=policy_learner(meta),
        )
    except ValueError as exc:
        raise config_error(exc, ("episodes", "seed", "rule_escape", "loop_escape")) from None
    # Progress goes to stderr so that --json leaves stdout to the one JSON object.
    evaluation = evaluate_with_progress(table, built, config, Console(stderr=True), video)
    if as_json:
        typer.echo(json.dumps(evaluation.to_dict()))
        return
    table_console().print(evaluation_table(evaluation, f"{policy.name} on {env}"))
    if video is not None:
        typer.echo(f"video saved to {video}")
