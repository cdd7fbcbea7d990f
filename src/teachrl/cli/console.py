"""``teachrl console``: the web teaching console (thin entry point).

The work is in :mod:`teachrl.console`; this command only translates flags.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from teachrl.cli import app, user_errors
from teachrl.cli.hearing import PhraseConfidenceOption
from teachrl.cli.tasks import TaskOption
from teachrl.errors import UserError, require
from teachrl.teachers.protocol import TEACHING_SPEED


@app.command("console")
@user_errors
def console_command(
    task: TaskOption = "pickplace",
    env: Annotated[
        str | None,
        typer.Option(
            help="The task's environment (pickplace: kinematic or fetch; navigation: irsim or "
            "practice); default: the task's."
        ),
    ] = None,
    policy: Annotated[
        Path | None, typer.Option(help="Start from this saved policy (JSON).")
    ] = None,
    out: Annotated[
        Path | None,
        typer.Option(
            help="Save the policy taught here after every episode and at the end (JSON); to go "
            "on teaching one, give it as --policy too."
        ),
    ] = None,
    condition: Annotated[
        str,
        typer.Option(
            help="hd-rl-fb (demonstrations, then learning with your feedback), hd-s-rl-fb (and "
            "practice in the simulator first and between episodes), rl-style conditions start "
            "knowing nothing; tamer and coach learn from your judgements and commands alone."
        ),
    ] = "hd-rl-fb",
    demos: Annotated[int, typer.Option(help="Scripted demonstrations to start from.")] = 5,
    demos_from: Annotated[
        Path | None, typer.Option(help="A demonstration dataset to start from instead.")
    ] = None,
    host: Annotated[
        str, typer.Option(help="Interface to listen on (127.0.0.1: this machine only).")
    ] = "127.0.0.1",
    port: Annotated[int, typer.Option(help="TCP port.")] = 8765,
    token: Annotated[
        str | None, typer.Option(help="Session token (default: a random one, in the URL).")
    ] = None,
    no_browser: Annotated[
        bool, typer.Option("--no-browser", help="Print the URL; do not open a browser.")
    ] = False,
    vocabulary: Annotated[
        Path | None,
        typer.Option(help="Vocabulary file (TOML); default: the task's, else the English one."),
    ] = None,
    speaker: Annotated[
        Path | None,
        typer.Option(
            help="Speaker profile for push-to-talk (created once the recognizer has adapted)."
        ),
    ] = None,
    phrase_confidence: PhraseConfidenceOption = None,
    store: Annotated[
        Path | None, typer.Option(help="Session records database (default: user data dir).")
    ] = None,
    no_record: Annotated[
        bool, typer.Option("--no-record", help="Do not record the session.")
    ] = False,
    speed: Annotated[
        float, typer.Option(help="The robot clock's speed (the teaching speed).")
    ] = TEACHING_SPEED,
    seed: Annotated[int, typer.Option(help="Seed of the tasks.")] = 0,
    ask_timeout: Annotated[
        float, typer.Option(help="Seconds the robot waits for an answer when it asks.")
    ] = 60.0,
) -> None:
    """Teach in the browser: watch the robot, click, type or speak, see it learn."""
    require("fastapi", "web")
    require("uvicorn", "web")
    from teachrl.cli.validate import (
        check_output_file,
        check_policy_out,
        check_speaker_file,
        hold_output,
        record_store,
    )
    from teachrl.console.server import ServeConfig, serve
    from teachrl.console.worker import ConsoleConfig

    check_speaker_file(speaker)
    check_output_file(out)
    hold_output(out)  # before its contents are judged: two runs would both save there
    check_policy_out(
        out,
        {
            "--store": record_store(store, not no_record),
            "--vocabulary": vocabulary,
            "--speaker": speaker,
            "--demos-from": demos_from,
        },
    )
    if out is not None and out.exists() and (policy is None or out.resolve() != policy.resolve()):
        raise UserError(
            f"{out} holds a policy: give it as --policy too to go on teaching it, or give "
            "another --out"
        )
    if demos_from is not None:
        from teachrl.storage.datasets import check_demonstrated_task

        check_demonstrated_task(demos_from, task)

    config = ConsoleConfig(
        task=task,
        env=env,
        condition=condition,
        policy=policy,
        demos=demos,
        demos_from=demos_from,
        out=out,
        vocabulary=vocabulary,
        store=store,
        record=not no_record,
        speed=speed,
        seed=seed,
        ask_timeout=ask_timeout,
    )
    serve(
        config,
        ServeConfig(
            host=host,
            port=port,
            token=token,
            speaker=speaker,
            phrase_confidence=phrase_confidence,
        ),
        not no_browser,
    )
