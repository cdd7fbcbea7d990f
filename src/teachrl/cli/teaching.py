"""``teachrl teach`` and ``teachrl demos record``: teaching from a terminal (thin entry points).

The work is in :mod:`teachrl.session.terminal` and :mod:`teachrl.session.recording`; these
commands only translate flags.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from teachrl.cli import app, interrupted, user_errors
from teachrl.cli.demos import demos_app
from teachrl.cli.hearing import PhraseConfidenceOption
from teachrl.cli.learning import refuse_unfinished, setting_difference, stored_meta, stored_task
from teachrl.cli.output import table_console
from teachrl.cli.tasks import EnvOption, RoomsOption, TaskOption, task_and_env, task_options
from teachrl.cli.validate import (
    AT_LEAST_ONE_EPISODE,
    check_output_dir,
    check_output_file,
    check_policy_out,
    check_speaker_file,
    hold_output,
    ranges,
    record_store,
    require_terminal,
    typed,
)
from teachrl.errors import NoDemonstrator, UserError
from teachrl.session.panels import summary
from teachrl.session.recording import RecordConfig, record_demonstrations
from teachrl.session.terminal import TeachConfig, teach
from teachrl.teachers.protocol import TEACHING_SPEED


@app.command("teach")
@user_errors
@ranges(episodes=AT_LEAST_ONE_EPISODE)
def teach_command(
    ctx: typer.Context,
    task: Annotated[
        str | None,
        typer.Option(
            "--task",
            help="The task (default: the --policy's, or with --resume the --out's; else "
            "pickplace).",
        ),
    ] = None,
    env: EnvOption = None,
    rooms: RoomsOption = None,
    policy: Annotated[
        Path | None, typer.Option(help="Start from this saved policy (JSON).")
    ] = None,
    demos: Annotated[
        int, typer.Option(help="Without --policy: scripted demonstrations to start from.")
    ] = 5,
    out: Annotated[
        Path | None, typer.Option("--out", "-o", help="Save the learned policy here (JSON).")
    ] = None,
    episodes: Annotated[int, typer.Option(help="Episodes to teach.")] = 5,
    vocabulary: Annotated[
        Path | None, typer.Option(help="Vocabulary file (TOML); default: the task's English one.")
    ] = None,
    voice: Annotated[bool, typer.Option("--voice", help="Listen to the microphone too.")] = False,
    speaker: Annotated[
        Path | None,
        typer.Option(
            help="With --voice: a speaker profile file; start adapted to the voice saved there "
            "and keep it up to date (created if missing)."
        ),
    ] = None,
    enroll: Annotated[
        bool,
        typer.Option(
            "--enroll", help="With --voice --speaker NEW_FILE: say each phrase when prompted first."
        ),
    ] = False,
    phrase_confidence: PhraseConfidenceOption = None,
    store: Annotated[
        Path | None, typer.Option(help="Session records database (default: user data dir).")
    ] = None,
    no_record: Annotated[
        bool, typer.Option("--no-record", help="Do not write session records.")
    ] = False,
    speed: Annotated[
        float,
        typer.Option(
            help="The fraction of full speed the robot moves at (0.25: the teaching speed of "
            "every benchmark; robot time is motion / speed, so compare sessions at one speed)."
        ),
    ] = TEACHING_SPEED,
    steps: Annotated[int | None, typer.Option(help="Longest episode, in steps.")] = None,
    seed: Annotated[int, typer.Option(help="Seed of the tasks.")] = 0,
    ask_timeout: Annotated[
        float, typer.Option(help="Seconds to wait for an answer when the robot asks.")
    ] = 60.0,
    resume: Annotated[
        bool,
        typer.Option(
            "--resume",
            help="Go on teaching the policy in --out (saved after each episode): --episodes more.",
        ),
    ] = False,
) -> None:
    """Watch the robot learn and correct it live: keys, typed words or (--voice) speech.
    With --out, the policy is saved after every episode and on Ctrl-C; --resume goes on."""
    if speaker is not None and not voice:
        raise UserError("--speaker is for --voice: add --voice, or drop --speaker")
    if phrase_confidence is not None and not voice:
        raise UserError(
            "--phrase-confidence is for --voice: add --voice, or drop --phrase-confidence"
        )
    start_from = out if resume else policy
    if typed(ctx, "demos") and start_from is not None:  # it was ignored: the policy is the start
        start = "--resume goes on from the policy in --out" if resume else "--policy is the start"
        raise UserError(f"--demos is for a start without a policy ({start}): drop --demos")
    if task is None:  # the policy's own task, as evaluate and policy show take it
        task = (stored_task(start_from) if start_from is not None else None) or "pickplace"
    task_and_env(task, env, rooms)
    check_output_file(out)
    hold_output(out)  # before its contents are judged: two runs would both save there
    options = task_options(task, rooms)
    resumed: dict[str, Any] = {}
    if resume:
        if out is None or not out.exists():
            raise UserError("--resume continues the policy in --out: give an existing --out file")
        if policy is not None:
            raise UserError("--resume starts from --out: drop --policy")
        policy = out
        resumed = resumable_meta(out, options)
    else:  # not a store, a vocabulary or another file than a policy: it would be lost
        check_policy_out(
            out,
            {
                "--store": record_store(store, not no_record),
                "--vocabulary": vocabulary,
                "--speaker": speaker,
            },
        )
    if not resume and out is not None and out.is_file() and out.stat().st_size > 0:
        # A person's teaching is hours of their time: never thrown away by a forgotten flag.
        refuse_unfinished(out, LEARN_RESUMES)
        raise UserError(
            f"{out} holds a policy: add --resume to go on teaching it, or give another --out "
            "(or remove the file) to start again"
        )
    if not enroll:  # enrolment makes the file, and checks its place itself
        check_speaker_file(speaker)
    config = TeachConfig(
        task=task,
        task_options=options,
        env=env,
        episodes=episodes,
        policy=policy,
        demos=demos,
        out=out,
        vocabulary=vocabulary,
        voice=voice,
        speaker=speaker,
        phrase_confidence=phrase_confidence,
        store=store,
        record=not no_record,
        speed=speed,
        steps=steps,
        seed=seed,
        ask_timeout=ask_timeout,
        resumed=resumed,
    )  # checks the values first: a wrong --speed is said before a missing terminal
    require_terminal("teach")
    if enroll:  # as `teachrl hear --enroll --speaker FILE`, then teach adapted to it
        from teachrl.cli.hearing import enroll_speaker

        enroll_speaker(vocabulary, speaker if voice else None)
    try:
        result = teach(config)
    except NoDemonstrator:  # learn's way on (--demos-from, other conditions) is not teach's
        raise UserError(
            f"task {config.task} has no scripted demonstrator: give --demos 0 to teach it from "
            "scratch, or --policy FILE to go on from a policy (teachrl learn --demos-from DIR, "
            "with demonstrations recorded by teachrl demos record)"
        ) from None
    if result.interrupted:
        # --resume starts from --out and refuses --policy beside it.
        without = ", without --policy," if policy is not None and not resume else ""
        kept = (
            f"the policy after {len(result.episodes)} episode(s) is saved to {result.saved}; "
            f"continue with the same command{without} and --resume"
            if result.saved is not None
            else "nothing was learned yet, so nothing was saved"
            if out is not None
            else "no policy saved (give --out to keep one)"
        )
        typer.secho(f"interrupted: {kept}", err=True, fg="yellow")
    console = table_console()
    console.print(summary(result.episodes))
    if result.session_id is not None:
        typer.echo(f"session {result.session_id} recorded")
    if result.saved is not None:
        typer.echo(f"policy saved to {result.saved}")
    if result.interrupted:
        raise typer.Exit(130)


LEARN_RESUMES = "continue it with teachrl learn --resume"
"""The way on from an interrupted learn run's checkpoint given to teach."""


def resumable_meta(out: Path, task_options: dict[str, Any]) -> dict[str, Any]:
    """What ``teach --resume`` carries on from the policy in ``out``: the meta of a taught
    policy (its episodes and origin), or {} for another policy.

    Raises:
        UserError: ``out`` is an interrupted ``learn`` run's checkpoint (``learn --resume``
            continues it: teaching over it would end its run), or was made in other rooms.
    """
    meta = stored_meta(out)
    refuse_unfinished(out, LEARN_RESUMES, meta)
    stored = meta.get("task_options")
    if isinstance(stored, dict) and stored != task_options:
        differs = setting_difference("task_options", stored, task_options)
        raise UserError(f"--resume: {out} was made with {differs}; resume with the same --rooms")
    return meta if meta.get("condition") == "teach" else {}


@demos_app.command("record")
@user_errors
def record_command(
    out: Annotated[Path, typer.Option("--out", "-o", help="Dataset directory to create.")],
    task: TaskOption = "pickplace",
    env: EnvOption = None,
    rooms: RoomsOption = None,
    count: Annotated[int, typer.Option(help="Demonstrations to record.")] = 3,
    steps: Annotated[int | None, typer.Option(help="Longest demonstration, in steps.")] = None,
    vocabulary: Annotated[
        Path | None, typer.Option(help="Vocabulary file (TOML) with the key bindings.")
    ] = None,
    seed: Annotated[int, typer.Option(help="Seed of the tasks.")] = 0,
) -> None:
    """Demonstrate the task yourself with keys (the vocabulary's commands); save a dataset."""
    task_and_env(task, env, rooms)
    check_output_dir(out)
    require_terminal("demos record")
    config = RecordConfig(
        env=env,
        task=task,
        task_options=task_options(task, rooms),
        out=out,
        count=count,
        steps=steps,
        vocabulary=vocabulary,
        seed=seed,
    )
    path, traces = record_demonstrations(config)
    if len(traces) < count:  # only Ctrl-C ends the recording before its count
        kept = "nothing recorded" if path is None else f"{len(traces)} of {count} saved to {path}"
        interrupted(kept)
    if path is None:
        typer.echo("nothing recorded")
        raise typer.Exit(1)
    typer.echo(f"{len(traces)} demonstration(s) saved to {path}")
