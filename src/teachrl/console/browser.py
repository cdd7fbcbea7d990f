"""Driving Debian's chromium with Playwright, as the console's tests and benchmark do.

No browser is ever downloaded (``playwright install`` is never run): Playwright drives the
system's ``/usr/bin/chromium``, headless, with a fresh profile, kept off the network beyond the
console it is pointed at.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

CHROMIUM = Path("/usr/bin/chromium")
"""Debian's chromium (the Makefile's system packages install it)."""
BROWSER_ARGS = (
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
)
"""No sandbox (containers), no GPU, no background traffic or updates."""


def launch_chromium(playwright: Any, profile: Path, extra: list[str] | None = None) -> Any:
    """A headless chromium with a fresh user-data-dir ``profile`` (a persistent context)."""
    return playwright.chromium.launch_persistent_context(
        str(profile),
        executable_path=str(CHROMIUM),
        headless=True,
        args=[*BROWSER_ARGS, *(extra or [])],
        viewport={"width": 1400, "height": 950},
    )
