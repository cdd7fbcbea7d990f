"""Serving the console: the worker, the hub, the hearing and uvicorn, started and stopped as one.

:func:`serve` is the plain function behind ``teachrl console`` (runs until Ctrl-C);
:class:`ConsoleServer` runs the same in background threads, for tests, benchmarks and scripts.
"""

from __future__ import annotations

import errno
import socket
import threading
import time as wallclock
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from teachrl.console.worker import ConsoleConfig, ConsoleWorker
from teachrl.errors import UserError, require


@dataclass(frozen=True)
class ServeConfig:
    """Where and how the console is served."""

    host: str = "127.0.0.1"
    """Interface to listen on (only this machine by default)."""
    port: int = 8765
    """TCP port (0: any free one)."""
    token: str | None = None
    """The session token (default: a random one, printed in the URL)."""
    speaker: Path | None = None
    """A speaker profile for push-to-talk: start adapted to that voice, keep it up to date."""
    min_confidence: float | None = None
    """Reject speech below this confidence (default: the recognizer's)."""
    phrase_confidence: float | None = None
    """The recognizer's ``keyword_phrase_confidence`` (default: off)."""

    def __post_init__(self) -> None:
        if not 0 <= self.port <= 65535:
            raise UserError(f"--port {self.port} is not a TCP port (0..65535)")
        if self.token is not None and (len(self.token) < 8 or not self.token.isprintable()):
            raise UserError("--token must be at least 8 printable characters")


class ConsoleServer:
    """The console in background threads: ``start()``, then ``url``; ``stop()`` at the end.

    Args:
        config: what the robot does.
        serve: where it is served.
        recorder: a ready session recorder (None: one on ``config.store``).
    """

    def __init__(
        self, config: ConsoleConfig, serve: ServeConfig | None = None, recorder: Any = None
    ) -> None:
        require("fastapi", "web")
        uvicorn: Any = require("uvicorn", "web")
        from teachrl.console.app import Console, create_app, new_token
        from teachrl.console.hearing import ConsoleHearing
        from teachrl.console.hub import Hub

        self.serve_config = serve or ServeConfig()
        self.token = self.serve_config.token or new_token()
        self.hub = Hub()
        self.worker = ConsoleWorker(config, self.hub, recorder=recorder)
        self.hearing = ConsoleHearing(
            self.worker.vocabulary_path,
            self.serve_config.speaker,
            self.serve_config.min_confidence,
            phrase_confidence=self.serve_config.phrase_confidence,
        )
        self.console = Console(self.worker, self.hub, self.hearing)
        self.app = create_app(self.console, self.token)
        self.port = self.serve_config.port or _free_port(self.serve_config.host)
        self._server = uvicorn.Server(
            uvicorn.Config(
                self.app,
                host=self.serve_config.host,
                port=self.port,
                log_level="warning",
                ws_max_size=1 << 20,
                lifespan="on",
            )
        )
        self._thread: threading.Thread | None = None

    @property
    def url(self) -> str:
        """The page's address, with its token."""
        host = self.serve_config.host
        shown = "127.0.0.1" if host in ("0.0.0.0", "") else host
        if ":" in shown:
            shown = f"[{shown}]"
        return f"http://{shown}:{self.port}/?token={self.token}"

    @property
    def alive(self) -> bool:
        """Whether the web server is still serving."""
        return self._thread is not None and self._thread.is_alive()

    def start(self, timeout: float = 60.0) -> ConsoleServer:
        """Start the robot and the web server; return once both are up.

        Raises:
            UserError: the robot could not start, or the port is taken.
        """
        check_address(self.serve_config.host, self.port)
        self.worker.start()
        self._thread = threading.Thread(target=self._server.run, name="uvicorn", daemon=True)
        self._thread.start()
        deadline = wallclock.monotonic() + timeout
        while not self._server.started:
            if not self._thread.is_alive() or wallclock.monotonic() > deadline:
                self.worker.stop()
                raise UserError(
                    f"cannot serve on {self.serve_config.host}:{self.port} (in use?); "
                    "choose another --port"
                )
            wallclock.sleep(0.02)
        return self

    def stop(self) -> None:
        """Stop serving and stop the robot (the record is closed)."""
        self._server.should_exit = True
        if self._thread is not None:
            self._thread.join(10.0)
            self._thread = None
        self.worker.stop()

    def __enter__(self) -> ConsoleServer:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()


def check_address(host: str, port: int) -> None:
    """Bind ``host:port`` once and let go, so that a wrong host or a taken port is one line
    that names it, before the robot starts (uvicorn would log its own error and exit).

    Raises:
        UserError: the host is not an address of this machine, or the port is taken.
    """
    try:
        family, kind, proto, _, address = socket.getaddrinfo(
            host or None, port, type=socket.SOCK_STREAM
        )[0]
    except (socket.gaierror, UnicodeError):
        raise UserError(
            f"--host {host}: not a host name or address; give one of this machine's "
            "(127.0.0.1: this machine only, 0.0.0.0: every interface)"
        ) from None
    with socket.socket(family, kind, proto) as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as uvicorn binds
        try:
            probe.bind(address)
        except OSError as exc:
            if exc.errno == errno.EADDRINUSE:
                raise UserError(
                    f"cannot serve on {host}:{port}: the port is in use; choose another --port"
                ) from None
            raise UserError(
                f"cannot serve on {host}:{port} ({exc.strerror or exc}); give another --host "
                "or --port"
            ) from None


def _free_port(host: str) -> int:
    with socket.socket() as s:
        s.bind((host if host not in ("", "0.0.0.0") else "127.0.0.1", 0))
        return int(s.getsockname()[1])


def serve(config: ConsoleConfig, where: ServeConfig, open_browser: bool = True) -> None:
    """Run the console until Ctrl-C: print the URL (with its token), open the browser."""
    import typer

    server = ConsoleServer(config, where).start()
    typer.echo(f"teachrl console: {server.url}")
    if where.host not in ("127.0.0.1", "localhost", "::1"):
        typer.echo(f"listening on {where.host}: anyone with the token can teach this robot")
    if open_browser:
        import webbrowser

        webbrowser.open(server.url)
    try:
        while server.alive:
            wallclock.sleep(0.5)
    except KeyboardInterrupt:
        pass
    finally:
        server.stop()
        recorded, saved = server.worker.session_id, config.out is not None and config.out.exists()
        if recorded is not None:
            typer.echo(f"session {recorded} recorded")
        if saved:
            typer.echo(f"policy saved to {config.out}")
        if recorded is None and not saved:  # a stop says so in one line, as every command's
            typer.echo("console stopped: nothing was kept (not recorded, and no --out policy)")
