"""Console fixtures: a served console on a free port, Debian's chromium driven by Playwright.

No browser is ever downloaded: Playwright drives the system's ``/usr/bin/chromium`` (the
Makefile installs it), headless, with a fresh profile per test.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import sqlite3
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("fastapi")
pytest.importorskip("uvicorn")

from teachrl.console.browser import CHROMIUM, launch_chromium
from teachrl.console.server import ConsoleServer, ServeConfig
from teachrl.console.worker import ConsoleConfig

SCREENSHOTS = os.environ.get("TEACHRL_SCREENSHOTS")
"""A directory to keep the page's screenshots in (docs/console.md shows them)."""


@contextlib.contextmanager
def served(tmp_path: Path, **overrides: Any) -> Iterator[ConsoleServer]:
    """A console on a free port of 127.0.0.1, its record in ``tmp_path``."""
    options: dict[str, Any] = {
        "store": tmp_path / "sessions.sqlite",
        "speed": 1.0,
        "ask_timeout": 2.0,
        "demos_dir": tmp_path / "demos",
    }
    options.update(overrides)
    server = ConsoleServer(ConsoleConfig(**options), ServeConfig(port=0)).start()
    try:
        yield server
    finally:
        server.stop()


def base_url(server: ConsoleServer) -> str:
    return server.url.split("/?")[0]


def events(server: ConsoleServer) -> list[dict[str, Any]]:
    """The feedback events of the server's session, as the SQLite record has them now."""
    store = server.worker.config.store
    assert store is not None
    conn = sqlite3.connect(store)
    conn.row_factory = sqlite3.Row
    try:
        rows = conn.execute(
            "SELECT * FROM events WHERE session_id = ? ORDER BY id", (server.worker.session_id,)
        ).fetchall()
    finally:
        conn.close()
    out = [dict(r) for r in rows]
    for r in out:
        r["extra"] = json.loads(r["extra"])
    return out


@pytest.fixture(scope="session")
def playwright_sync() -> Iterator[Any]:
    """Playwright, with the system chromium."""
    sync_api = pytest.importorskip("playwright.sync_api")
    if not CHROMIUM.exists():
        pytest.skip("Debian's chromium is not installed (apt-get install chromium)")
    with sync_api.sync_playwright() as p:
        yield p


@pytest.fixture
def browser(playwright_sync: Any, tmp_path: Path) -> Iterator[Any]:
    """A headless chromium with a fresh profile (a persistent context: one browser)."""
    context = launch(playwright_sync, tmp_path / "profile")
    try:
        yield context
    finally:
        context.close()


def launch(playwright: Any, profile: Path, extra: list[str] | None = None) -> Any:
    """Debian's chromium, headless, with a fresh user-data-dir."""
    return launch_chromium(playwright, profile, extra)


def shot(page: Any, name: str) -> None:
    """Keep a screenshot of the page where ``TEACHRL_SCREENSHOTS`` says."""
    if SCREENSHOTS:
        Path(SCREENSHOTS).mkdir(parents=True, exist_ok=True)
        page.screenshot(path=str(Path(SCREENSHOTS) / f"{name}.png"))


def spoken_wav(text: str, path: Path) -> Path:
    """``text`` said by espeak-ng, as 16 kHz mono WAV with a little silence around it."""
    if shutil.which("espeak-ng") is None or shutil.which("sox") is None:
        pytest.skip("espeak-ng and sox are needed for spoken audio")
    raw = path.with_suffix(".raw.wav")
    subprocess.run(["espeak-ng", "-w", str(raw), text], check=True)
    subprocess.run(
        ["sox", str(raw), "-r", "16000", "-c", "1", "-b", "16", str(path), "pad", "0.3", "0.8"],
        check=True,
    )
    return path


@pytest.fixture
def kit() -> Any:
    """These helpers (served, base_url, events, launch, shot, spoken_wav) for the tests."""
    return sys.modules[__name__]
