"""``teachrl hear``: recognize one spoken feedback recording and say what it means."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from teachrl.cli import app, user_errors


@app.command("hear")
@user_errors
def hear(
    file: Annotated[Path, typer.Argument(help="A WAV recording (any rate, mono or stereo).")],
    json_output: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
    vocabulary: Annotated[
        Path | None, typer.Option(help="Vocabulary TOML file (default: the paper's).")
    ] = None,
    min_confidence: Annotated[
        float | None, typer.Option(help="Reject results below this confidence (0..1).")
    ] = None,
) -> None:
    """Print what was heard in FILE and what it means (reward, command or control)."""
    from teachrl.speech.recognizer import describe, hear_file, to_json

    result = hear_file(file, vocabulary, min_confidence)
    typer.echo(to_json(result) if json_output else describe(result))
