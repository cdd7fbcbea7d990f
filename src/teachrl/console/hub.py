"""The hub: the worker's messages and pictures, fanned out to every tab that watches.

The worker thread calls :meth:`Hub.publish` and :meth:`Hub.frame`; they never block it: each
tab (:class:`Client`) has its own bounded queue on the server's event loop, and only the newest
picture is kept for it, so a slow tab skips pictures and, if it falls too far behind with
messages, is disconnected (it reconnects and catches up from :meth:`Hub.catch_up`).
"""

from __future__ import annotations

import asyncio
import threading
from collections import deque
from typing import Any

TIMELINE = 300
"""Feedback entries (applied, heard) kept for a tab that connects later."""
CLIENT_QUEUE = 2000
"""Messages a tab may fall behind by before it is dropped."""


class Client:
    """One open tab: its message queue and its newest picture (server event loop only)."""

    def __init__(self) -> None:
        self.messages: asyncio.Queue[dict[str, Any]] = asyncio.Queue(CLIENT_QUEUE)
        self.frame_ready = asyncio.Event()
        self.overflowed = False
        self.frames_sent = 0

    def push(self, message: dict[str, Any]) -> None:
        """Queue a message; a tab too far behind is marked to be dropped."""
        if self.overflowed:
            return
        try:
            self.messages.put_nowait(message)
        except asyncio.QueueFull:
            self.overflowed = True
            self.frame_ready.set()  # wake the sender, which closes the socket


class Hub:
    """Fans messages and pictures out to the tabs; keeps what a new tab needs to catch up."""

    def __init__(self) -> None:
        self._loop: asyncio.AbstractEventLoop | None = None
        self._clients: set[Client] = set()
        self._lock = threading.Lock()
        self.timeline: deque[dict[str, Any]] = deque(maxlen=TIMELINE)
        self.rules: list[dict[str, Any]] = []
        self.question: dict[str, Any] | None = None
        self.latest_frame: bytes | None = None
        self.frame_seq = 0
        self.published = 0

    def bind(self, loop: asyncio.AbstractEventLoop) -> None:
        """The server's event loop, where tabs are served."""
        self._loop = loop

    def add(self, client: Client) -> None:
        with self._lock:
            self._clients.add(client)

    def remove(self, client: Client) -> None:
        with self._lock:
            self._clients.discard(client)

    @property
    def clients(self) -> int:
        """Tabs connected now."""
        return len(self._clients)

    # -- from the worker (any thread) ------------------------------------------------------
    def publish(self, message: dict[str, Any]) -> None:
        """Send ``message`` to every tab (and keep what a later tab must see)."""
        kind = message.get("type")
        with self._lock:
            self.published += 1
            if kind in ("applied", "heard"):
                self.timeline.append(message)
            elif kind == "question":
                self.question = message.get("question")
            elif kind == "episode" and message.get("rules") is not None:
                self.rules = message["rules"]
            clients = list(self._clients)
        loop = self._loop
        if loop is None or loop.is_closed():
            return
        for client in clients:
            loop.call_soon_threadsafe(client.push, message)

    def frame(self, jpeg: bytes) -> None:
        """A new picture of the robot; each tab gets the newest when it is ready for one."""
        with self._lock:
            self.latest_frame = jpeg
            self.frame_seq += 1
            clients = list(self._clients)
        loop = self._loop
        if loop is None or loop.is_closed():
            return
        for client in clients:
            loop.call_soon_threadsafe(client.frame_ready.set)

    # -- for a tab that connects -----------------------------------------------------------
    def catch_up(self) -> dict[str, Any]:
        """What a tab that (re)connects needs: the timeline, the rules, an open question."""
        with self._lock:
            return {
                "timeline": list(self.timeline),
                "rules": list(self.rules),
                "question": self.question,
            }
