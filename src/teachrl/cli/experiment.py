"""``teachrl experiment paper``: reproduce the paper's section 4 (Figure 5, Table 2, the tests).

A thin entry point: it builds a :class:`~teachrl.experiments.paper.PaperConfig`, calls
:func:`~teachrl.experiments.runner.run_experiment` with a progress bar over repetitions and
prints the summary; the experiment directory holds the report.
"""

from __future__ import annotations

import datetime as dt
from pathlib import Path
from typing import Annotated, Any

import typer
from rich import box
from rich.console import Console
from rich.table import Table

from teachrl.cli import app, interrupted, user_errors
from teachrl.cli.output import table_console
from teachrl.cli.progress import progress_bar
from teachrl.cli.tasks import (
    AskOption,
    CommandMarginOption,
    RoomsOption,
    TaskOption,
    task_and_env,
    task_options,
)
from teachrl.cli.validate import AT_LEAST_ONE_EPISODE, config_error, parse_options, ranges
from teachrl.errors import NoDemonstrator, UserError
from teachrl.experiments.metrics import SNAPSHOT_EVERY, SNAPSHOT_TASKS
from teachrl.experiments.paper import (
    DEFAULT_CONDITIONS,
    DEFAULT_EPISODES,
    EXPERIMENT_CONDITIONS,
    PaperConfig,
)
from teachrl.experiments.records import RepetitionRecord
from teachrl.experiments.render import ratio_text
from teachrl.experiments.runner import REPS_DIR, ExperimentResult, prepare, run_experiment
from teachrl.tasks import get_task

experiment_app = typer.Typer(help="Reproduce the paper's experiments.", no_args_is_help=True)
app.add_typer(experiment_app, name="experiment")


RESUME = "run the same command again to resume"


def default_out(prefix: str = "paper") -> Path:
    """``runs/<prefix>-<date>``: one experiment directory per day unless told otherwise; with
    none for today, yesterday's when it was left unfinished (it has no ``results.json``, which
    the paper's experiment writes at its end), so that the same command resumes a run stopped
    before midnight. Older ones are not taken: an abandoned run must not catch every later
    one. (The peers write ``results.json`` at every checkpoint, so theirs is never taken: give
    ``--out`` to resume them on another day.)"""
    today = dt.date.today()
    name = Path("runs") / f"{prefix}-{today.isoformat()}"
    before = Path("runs") / f"{prefix}-{(today - dt.timedelta(days=1)).isoformat()}"
    if name.exists() or not (before / "experiment.json").is_file():
        return name
    return name if (before / "results.json").exists() else before


def kept_repetitions(config: PaperConfig) -> str:
    """What an interrupted experiment kept: how many finished repetitions, and how to go on."""
    done = len(list((config.out / REPS_DIR).glob("*.json")))
    if not done:
        return (
            f"no repetition had finished, none is kept in {config.out}; run the same command "
            "again to start it"
        )
    kept = "1 finished repetition is" if done == 1 else f"{done} finished repetitions are"
    return f"{kept} kept in {config.out}; {RESUME}"


def make_paper_config(**fields: Any) -> PaperConfig:
    """A :class:`PaperConfig`, with its validation errors as user errors."""
    try:
        return PaperConfig(**fields)
    except ValueError as exc:
        raise config_error(exc, fields) from None


def run_with_progress(config: PaperConfig, console: Console) -> ExperimentResult:
    """:func:`run_experiment` with a rich progress bar over repetitions on ``console``."""
    prepare(config)  # a user's mistake is one line, not a line under a half-drawn bar
    total = len(config.conditions) * config.reps
    with progress_bar(console, total, "repetitions", remaining=True) as update:

        def on_repetition(record: RepetitionRecord, done: int, _total: int) -> None:
            info = (
                f"{record.condition} #{record.rep}: "
                f"test {record.test.success:.0%}, {record.wall_time:.0f} s"
            )
            update(info, done)

        return run_experiment(config, on_repetition=on_repetition)


def results_table(results: dict[str, Any]) -> Table:
    """The experiment's summary: convergence, Table 2's total and the test, per condition."""
    # Compact enough for an 80-column log: a pipe's console is 80 wide.
    table = Table(
        title="paper experiment, until convergence (≥: some repetitions never converged)",
        box=box.SIMPLE_HEAD,
        pad_edge=False,
        padding=(0, 1),
        collapse_padding=True,
    )
    table.add_column("condition", no_wrap=True)
    for column in ("conv.", "ep.", "robot s", "total s", "success", "incompl.", "failed"):
        table.add_column(column, justify="right", no_wrap=True)
    for c in results["conditions"].values():
        bound = "≥ " if c["lower_bound"] else ""
        t = c["test"]
        table.add_row(
            c["label"],
            f"{c['converged']}/{c['repetitions']}",
            f"{bound}{c['episodes_to_converge']:.1f}",
            f"{bound}{c['total_robot_time_s']:,.1f}",
            f"{bound}{c['table2_total_s']:,.1f}",
            f"{t['success']:.1%}",
            f"{t['incomplete']:.1%}",
            f"{t['failed']:.1%}",
        )
    s = results.get("speedup") or {}
    if s:
        task = get_task(results["config"].get("task", "pickplace"))
        paper = task.paper_figures
        table.caption = (
            f"RL / HD + S + RL + FB robot time: {ratio_text(s['robot_time'])}"
            + (f" (paper x{s['paper_rl']:.2f}, on its RL time)" if paper else "")
            + f"; Table 2 totals {ratio_text(s['table2_total'])}"
            + (f" (paper x{s['paper_total']:.2f})" if paper else "")
            + f"; {s['bound']}"
        )
    return table


def parse_conditions(text: str) -> tuple[str, ...]:
    """``rl,hd-rl`` as a tuple of known condition names."""
    names = tuple(n.strip() for n in text.split(",") if n.strip())
    for name in names:
        if name not in EXPERIMENT_CONDITIONS:
            raise UserError(
                f"unknown condition {name!r}; choose from {', '.join(EXPERIMENT_CONDITIONS)}"
            )
    return names


@experiment_app.command("paper")
@user_errors
@ranges(episodes=AT_LEAST_ONE_EPISODE)
def paper_command(
    task: TaskOption = "pickplace",
    env: Annotated[
        str | None,
        typer.Option(help="Robot environment (pickplace: fetch or kinematic; navigation: irsim)."),
    ] = None,
    rooms: RoomsOption = None,
    reps: Annotated[int, typer.Option(help="Repetitions per condition.")] = 12,
    seed: Annotated[int, typer.Option(help="Seed of the whole experiment.")] = 0,
    out: Annotated[
        Path | None,
        typer.Option(help="Experiment directory (resumed if it exists); default runs/paper-DATE."),
    ] = None,
    episodes: Annotated[
        int, typer.Option(help="Real episodes per repetition (the same for every condition).")
    ] = DEFAULT_EPISODES,
    snapshot_every: Annotated[
        int, typer.Option(help="Real episodes between the policy snapshots that judge convergence.")
    ] = SNAPSHOT_EVERY,
    snapshot_tasks: Annotated[
        int, typer.Option(help="Held-out tasks each policy snapshot is scored on.")
    ] = SNAPSHOT_TASKS,
    demos: Annotated[int, typer.Option(help="Scripted demonstrations per repetition.")] = 5,
    ask: AskOption = PaperConfig.ask,
    command_margin: CommandMarginOption = PaperConfig.command_margin,
    rule_escape: Annotated[
        bool,
        typer.Option(help="Tests give up a generalized rule that gets the robot nowhere."),
    ] = PaperConfig.rule_escape,
    loop_escape: Annotated[
        int,
        typer.Option(
            help="Tests: entries into one r-state before its next-best r-action (0: off)."
        ),
    ] = PaperConfig.loop_escape,
    conditions: Annotated[str, typer.Option(help="Comma-separated conditions to run.")] = ",".join(
        DEFAULT_CONDITIONS
    ),
    simulation_seconds: Annotated[
        float, typer.Option(help="Simulated practice after each real episode (robot s).")
    ] = 4.0,
    practice_first: Annotated[
        float | None,
        typer.Option(
            help="Simulated practice before the first real episode (robot s; default: the task's)."
        ),
    ] = None,
    test_episodes: Annotated[int, typer.Option(help="Random test tasks per policy.")] = 100,
    backend: Annotated[str, typer.Option(help="Where repetitions run: local or ray.")] = "local",
    address: Annotated[
        str | None, typer.Option(help="Ray cluster address (default: a local Ray).")
    ] = None,
    workers: Annotated[int, typer.Option(help="Repetitions at once.")] = 2,
    teacher_option: Annotated[
        list[str] | None, typer.Option(help="A simulated-teacher setting, key=value (repeatable).")
    ] = None,
) -> None:
    """The paper's four conditions and RL + FB (--conditions), repeated; writes Figure 5,
    Table 2, tests and results.json."""
    _, env = task_and_env(task, env, rooms, robot=True)
    config = make_paper_config(
        out=out or default_out(),
        task=task,
        task_options=task_options(task, rooms),
        env=env,
        reps=reps,
        seed=seed,
        conditions=parse_conditions(conditions),
        episodes=episodes,
        snapshot_every=snapshot_every,
        snapshot_tasks=snapshot_tasks,
        demos=demos,
        ask=ask,
        command_margin=command_margin,
        rule_escape=rule_escape,
        loop_escape=loop_escape,
        simulation_seconds=simulation_seconds,
        practice_first=practice_first,
        test_episodes=test_episodes,
        teacher_options=parse_options(teacher_option),
        backend=backend,
        address=address,
        workers=workers,
    )
    try:
        result = run_with_progress(config, Console(stderr=True))
    except KeyboardInterrupt:
        interrupted(kept_repetitions(config))
    except NoDemonstrator:  # learn's way on (--demos-from) is not the experiment's
        raise UserError(
            f"task {task} has no scripted demonstrator: define demonstrate(env, count, rng) on "
            "it, or choose --conditions without demonstrations (rl; rl-fb for a task with an "
            "expert)"
        ) from None
    table_console().print(results_table(result.results))
    typer.echo(
        f"{result.ran} repetitions run, {len(result.records) - result.ran} resumed; "
        f"report in {config.out / 'report.md'}"
    )


@experiment_app.command("peers")
@user_errors
def peers_command(
    env: Annotated[
        str, typer.Option(help="Robot environment (one with a standard env).")
    ] = "fetch",
    seed: Annotated[int, typer.Option(help="Seed of the whole comparison.")] = 0,
    out: Annotated[
        Path | None,
        typer.Option(help="Experiment directory (resumed if it exists); default runs/peers-DATE."),
    ] = None,
    budget_steps: Annotated[
        int | None,
        typer.Option(
            help="Env steps per RL peer, DAgger and HIL-SERL (default 10,000: about an hour)."
        ),
    ] = None,
    reps: Annotated[int, typer.Option(help="Repetitions (seeds) per method.")] = 1,
    methods: Annotated[str | None, typer.Option(help="Comma-separated methods to run.")] = None,
    workers: Annotated[int, typer.Option(help="Runs at once (one core each).")] = 2,
    quick: Annotated[
        bool,
        typer.Option("--quick", help="A tiny run that checks the report's shape (not results)."),
    ] = False,
    device: Annotated[
        str, typer.Option(help="Where TQC/SAC's networks run: cpu, cuda, mps or auto.")
    ] = "cpu",
) -> None:
    """TQC/SAC+HER, BC, DAgger and HIL-SERL beside teachrl on the same held-out tasks and clock."""
    from teachrl.experiments import peers

    fields: dict[str, Any] = {"quick": quick, "workers": workers, "reps": reps, "seed": seed}
    fields["device"] = device
    fields.update(env=env, out=out or default_out("peers"))
    if quick:
        fields.update(budget_steps=200, test_episodes=3, teachrl_episodes=2)
    if budget_steps is not None:
        fields["budget_steps"] = budget_steps
    if methods:
        fields["methods"] = tuple(m.strip() for m in methods.split(",") if m.strip())
    try:
        config = peers.PeersConfig(**fields)
    except ValueError as exc:
        raise config_error(exc, fields) from None
    with progress_bar(Console(stderr=True), None, "methods") as update:

        def on_job(done: int, total: int, method: str, rep: int) -> None:
            update(f"{method} #{rep} done", done, total)

        try:
            results = peers.run_peers(config, on_job)
        except KeyboardInterrupt:
            interrupted(f"the finished runs and checkpoints are kept in {config.out}; {RESUME}")
    typer.echo(peers.table_md(results))
    typer.echo(peers.targets_md(results))
    typer.echo(f"report in {config.out / 'report.md'}")


def run_main(console: Console | None = None, config: Any | None = None) -> dict[str, Any]:
    """The main job of ``make run``: a short version of the paper's experiment on Fetch.

    The four conditions (RL, HD + RL, HD + S + RL, HD + S + RL + FB) and RL + FB, 3 repetitions
    each with fewer episodes than the full experiment (a few minutes on 2 cores), into
    ``runs/run-<date>`` (resumed if it exists, or yesterday's left unfinished:
    :func:`default_out`); prints the summary and where the report is. Returns
    ``results.json``'s content. ``config`` (a
    :class:`~teachrl.experiments.paper.PaperConfig`) replaces the short version.
    """
    from teachrl.experiments.paper import PaperConfig

    console = console or table_console()
    if config is None:
        config = PaperConfig(out=default_out("run"), env="fetch", reps=3, episodes=80)
    try:
        result = run_with_progress(config, Console(stderr=True))
    except KeyboardInterrupt:
        interrupted(kept_repetitions(config))
    console.print(results_table(result.results))
    console.print(f"report: {config.out / 'report.md'} (figure5.png, table2.md, results.json)")
    return result.results


@app.command("run")
@user_errors
def run_command() -> None:
    """The main job (make run): a short version of the paper's experiment on Fetch."""
    run_main()
