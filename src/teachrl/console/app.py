"""The console's web application: the page, a small JSON API and one websocket per tab.

Every request and websocket needs the session token (``Authorization: Bearer T`` or
``?token=T``): without it the answer is 401 and nothing is applied. Every message is validated
(type, size, known phrase); a bad one is an error to that client, never a crash of the session.
No CORS headers are sent, so other sites' pages cannot read the API.

The API (for scripts and tests; the page uses the websocket for the same things):

- ``GET /api/state``: episode, step, r-state, rule, success rate, robot time, question, controls;
- ``POST /api/say`` ``{"text": "good"}``: as if typed (an unknown phrase is a 400 naming it);
- ``POST /api/audio`` with a WAV body: what ``teachrl hear --json`` returns, and applied;
- ``POST /api/answer`` ``{"question": 3, "action": "move(up)"}``: answer the robot's question;
- ``POST /api/control`` ``{"action": "pause" | "resume" | "step" | "start" | "stop" | "speed"}``;
- ``POST /api/demos`` ``{"action": "record" | "done" | "save" | "learn"}``: demonstrations;
- ``GET /api/policy`` (the policy JSON), ``/api/rules``, ``/api/vocabulary``, ``/api/sessions``,
  ``/api/sessions/{id}`` (a past session's events and curve).
"""

from __future__ import annotations

import asyncio
import contextlib
import functools
import hmac
import json
import secrets
from collections.abc import Awaitable, Callable
from pathlib import Path
from typing import Any
from urllib.parse import parse_qs

from fastapi import FastAPI, Request, WebSocket, WebSocketDisconnect
from fastapi.responses import JSONResponse, Response

from teachrl.console.hearing import MAX_WAV_BYTES, ConsoleHearing
from teachrl.console.hub import Client, Hub
from teachrl.console.worker import ConsoleWorker
from teachrl.core.vocabulary import MeaningKind
from teachrl.errors import NotFound, UserError
from teachrl.teachers.console import UnknownPhrase

STATIC = Path(__file__).parent / "static"
"""The page: plain HTML, CSS and one JavaScript module; no build step, nothing fetched."""
MAX_JSON_BYTES = 4096
"""The largest JSON request or websocket text message."""
CALL_TIMEOUT = 10.0
"""Seconds a request waits for the worker (it serves calls between steps)."""
CONTROL_ACTIONS = ("pause", "resume", "step", "start", "stop", "speed")
DEMO_ACTIONS = ("record", "done", "save", "learn")

Scope = dict[str, Any]
Receive = Callable[[], Awaitable[dict[str, Any]]]
Send = Callable[[dict[str, Any]], Awaitable[None]]


def new_token() -> str:
    """A random session token (URL-safe)."""
    return secrets.token_urlsafe(18)


class BadMessage(ValueError):
    """A request or websocket message that is malformed (answered 400, or an error message)."""


def _token_of(scope: Any) -> str | None:
    """The token a request carries: ``Authorization: Bearer T``, else ``?token=T``."""
    for name, value in scope.get("headers", []):
        if name == b"authorization":
            text = str(value.decode("latin-1"))
            if text.lower().startswith("bearer "):
                return text[7:].strip()
    query = parse_qs(scope.get("query_string", b"").decode("latin-1"))
    tokens = query.get("token")
    return str(tokens[0]) if tokens else None


class TokenGuard:
    """ASGI middleware: every HTTP request and websocket must carry the token, else 401."""

    def __init__(self, app: Any, token: str) -> None:
        self.app = app
        self.token = token.encode()

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        given = _token_of(scope)
        if given is not None and hmac.compare_digest(given.encode(), self.token):
            await self.app(scope, receive, send)
            return
        body = json.dumps({"error": "missing or wrong token: use the URL teachrl printed"})
        headers = [(b"content-type", b"application/json"), (b"www-authenticate", b"Bearer")]
        if scope["type"] == "http":
            await send({"type": "http.response.start", "status": 401, "headers": headers})
            await send({"type": "http.response.body", "body": body.encode()})
            return
        await receive()  # websocket.connect
        if "websocket.http.response" in scope.get("extensions", {}):
            await send({"type": "websocket.http.response.start", "status": 401, "headers": headers})
            await send({"type": "websocket.http.response.body", "body": body.encode()})
        else:
            await send({"type": "websocket.close", "code": 1008})


def _object(raw: bytes | str) -> dict[str, Any]:
    """A JSON object from a request body or message, size-checked."""
    if len(raw) > MAX_JSON_BYTES:
        raise BadMessage(f"message too large (at most {MAX_JSON_BYTES} bytes)")
    try:
        value = json.loads(raw)
    except (json.JSONDecodeError, UnicodeDecodeError):
        raise BadMessage("not valid JSON") from None
    if not isinstance(value, dict):
        raise BadMessage("a JSON object is expected")
    return value


def _field(data: dict[str, Any], name: str, kind: type | tuple[type, ...]) -> Any:
    value = data.get(name)
    if not isinstance(value, kind) or (isinstance(value, bool) and kind is not bool):
        names = kind.__name__ if isinstance(kind, type) else " or ".join(k.__name__ for k in kind)
        raise BadMessage(f"{name!r} must be a {names}")
    return value


class Console:
    """What the routes act on: the worker, the hub, the hearing; one per served session."""

    def __init__(self, worker: ConsoleWorker, hub: Hub, hearing: ConsoleHearing) -> None:
        self.worker = worker
        self.hub = hub
        self.hearing = hearing

    async def in_worker(self, fn: Callable[[], Any]) -> Any:
        """Run ``fn`` in the worker thread between steps."""
        future = self.worker.call(fn)
        try:
            return await asyncio.wait_for(asyncio.wrap_future(future), CALL_TIMEOUT)
        except TimeoutError:
            raise UserError("the robot is busy (waiting for an answer?); try again") from None

    # -- feedback ----------------------------------------------------------------------------
    def say(self, data: dict[str, Any]) -> dict[str, Any]:
        """A phrase from the page (button, key, typed) or a script."""
        text = _field(data, "text", str)
        how = data.get("input", "api")
        if how not in ("button", "key", "typed", "api"):
            raise BadMessage("'input' must be button, key, typed or api")
        try:
            given = self.worker.teacher.say(text, how)
        except UnknownPhrase as exc:
            raise BadMessage(str(exc)) from None
        queued = {
            "type": "queued",
            "id": given.id,
            "text": given.text,
            "input": how,
            "meaning": given.meaning.describe(),
            "kind": given.meaning.kind.value,
        }
        self.hub.publish(queued)
        return queued

    def answer(self, data: dict[str, Any]) -> dict[str, Any]:
        question = _field(data, "question", int)
        action = _field(data, "action", str)
        try:
            self.worker.answer(question, action)
        except ValueError as exc:  # UnknownPhrase, or an unparsable action
            raise BadMessage(str(exc)) from None
        return {"answered": question, "action": action}

    def control(self, data: dict[str, Any]) -> dict[str, Any]:
        action = _field(data, "action", str)
        w = self.worker
        if action not in CONTROL_ACTIONS:
            raise BadMessage(f"'action' must be one of {', '.join(CONTROL_ACTIONS)}")
        if action == "speed":
            speed = _field(data, "speed", (int, float))
            try:
                w.set_speed(float(speed))
            except ValueError as exc:
                raise BadMessage(str(exc)) from None
        elif action in ("pause", "resume"):
            w.set_paused(action == "pause")
        elif action == "step":
            w.step_once()
        else:
            w.set_running(action == "start")
        controls = w.controls()
        self.hub.publish({"type": "control", **controls})
        return controls

    async def demos(self, data: dict[str, Any]) -> dict[str, Any]:
        action = _field(data, "action", str)
        w = self.worker
        if action not in DEMO_ACTIONS:
            raise BadMessage(f"'action' must be one of {', '.join(DEMO_ACTIONS)}")
        if action == "record":
            w.begin_demonstration()
            result: dict[str, Any] = {"mode": "demo"}
        elif action == "done":
            w.end_demonstrations()
            result = {"mode": "learn"}
        elif action == "save":
            path = await self.in_worker(w.save_demonstrations)
            result = {"saved": str(path), "count": len(w.demonstrations)}
        else:
            replayed = await self.in_worker(w.learn_from_demonstrations)
            result = {"learned": len(w.demonstrations), "transitions": replayed}
        self.hub.publish({"type": "control", **w.controls()})
        self.hub.publish({"type": "demo", "event": action, **result})
        return result

    async def hear(self, pcm: bytes) -> list[dict[str, Any]]:
        """Push-to-talk audio: recognize it (off the event loop), apply what was accepted."""
        results = await asyncio.to_thread(self.hearing.hear_pcm, pcm)
        return [self.apply_heard(r, "push-to-talk") for r in results]

    def apply_heard(self, result: Any, how: str) -> dict[str, Any]:
        """Tell the tabs what was heard; queue it when the recognizer accepted it."""
        heard = {"type": "heard", "via": how, **result.to_dict(), "id": None, "accepted": False}
        if result.text is not None:
            given = self.worker.teacher.say(
                result.text,
                "speech",
                result.confidence,
                result.intensity,
                {"loudness": result.loudness, "nbest": list(result.nbest), "via": how},
            )
            heard.update(id=given.id, accepted=True, meaning=given.meaning.describe())
        self.hub.publish(heard)
        return heard

    def vocabulary(self) -> list[dict[str, Any]]:
        out = []
        for m in self.worker.vocabulary:
            entry: dict[str, Any] = {"phrase": m.phrase, "kind": m.kind.value, "key": m.key}
            if m.kind is MeaningKind.QUALIFIER:
                entry["reward"] = m.reward
            elif m.kind is MeaningKind.COMMAND:
                entry["command"] = str(m.command)
            else:
                entry["control"] = m.control
            out.append(entry)
        return out

    def hello(self) -> dict[str, Any]:
        """The first message to a tab: everything it needs to draw the page now."""
        return {
            "type": "hello",
            "state": self.worker.state(),
            "vocabulary": self.vocabulary(),
            "curve": list(self.worker.curve),
            "max_audio_seconds": self.hearing.max_seconds,
            **self.hub.catch_up(),
        }


def create_app(console: Console, token: str) -> Any:
    """The ASGI application serving ``console`` behind ``token``."""

    @contextlib.asynccontextmanager
    async def lifespan(app: Any) -> Any:
        console.hub.bind(asyncio.get_running_loop())
        yield

    app = FastAPI(
        title="teachrl console", docs_url=None, redoc_url=None, openapi_url=None, lifespan=lifespan
    )
    store = console.worker.config.store

    def error(status: int, message: str) -> JSONResponse:
        return JSONResponse({"error": message}, status_code=status)

    async def body_of(request: Any, limit: int) -> bytes:
        data = bytearray()
        async for chunk in request.stream():
            data += chunk
            if len(data) > limit:
                raise BadMessage(f"request body too large (at most {limit} bytes)")
        return bytes(data)

    def guarded(fn: Callable[..., Awaitable[Any]]) -> Callable[..., Awaitable[Any]]:
        """Bad input is a 400 (413 for size, 404 for what is not there) with a JSON error,
        never a crash."""

        @functools.wraps(fn)
        async def wrapper(*args: Any, **kwargs: Any) -> Any:
            try:
                return await fn(*args, **kwargs)
            except BadMessage as exc:
                status = 413 if "too large" in str(exc) else 400
                return error(status, str(exc))
            except NotFound as exc:
                return error(404, str(exc))
            except UserError as exc:
                return error(400, str(exc))

        return wrapper

    @app.get("/")
    async def index(request: Request) -> Any:
        page = (STATIC / "index.html").read_text(encoding="utf-8")
        token = _token_of(request.scope) or ""
        page = page.replace("{{TOKEN}}", token)
        return Response(page, media_type="text/html", headers={"cache-control": "no-store"})

    @app.get("/static/{name}")
    async def static(name: str) -> Any:
        files = {p.name: p for p in STATIC.iterdir() if p.suffix in (".js", ".css")}
        path = files.get(name)
        if path is None:
            return error(404, f"no file {name!r}")
        kind = "text/javascript" if path.suffix == ".js" else "text/css"
        return Response(path.read_bytes(), media_type=kind)

    @app.get("/api/state")
    async def state() -> Any:
        return console.worker.state()

    @app.get("/api/vocabulary")
    async def vocabulary() -> Any:
        return console.vocabulary()

    def json_route(path: str, handler: Callable[[dict[str, Any]], Any]) -> None:
        """``POST path`` with a JSON object body, answered with what ``handler`` returns."""

        @guarded
        async def endpoint(request: Request) -> Any:
            result = handler(_object(await body_of(request, MAX_JSON_BYTES)))
            return await result if asyncio.iscoroutine(result) else result

        app.post(path, name=path)(endpoint)

    json_route("/api/say", console.say)
    json_route("/api/answer", console.answer)
    json_route("/api/control", console.control)
    json_route("/api/demos", console.demos)

    @app.post("/api/audio")
    @guarded
    async def audio(request: Request) -> Any:
        data = await body_of(request, MAX_WAV_BYTES)
        result = await asyncio.to_thread(console.hearing.hear_wav, data)
        heard = console.apply_heard(result, "upload")
        return {**result.to_dict(), "applied": heard["id"]}

    @app.get("/api/policy")
    @guarded
    async def policy() -> Any:
        document = await console.in_worker(console.worker.policy_document)
        name = f"policy-session-{console.worker.session_id or 0}.json"
        return Response(
            json.dumps(document, indent=1),
            media_type="application/json",
            headers={"content-disposition": f'attachment; filename="{name}"'},
        )

    @app.get("/api/rules")
    @guarded
    async def rules() -> Any:
        return await console.in_worker(console.worker.rules)

    @app.get("/api/sessions")
    @guarded
    async def sessions() -> Any:
        from teachrl.storage.sessions import list_sessions

        return await asyncio.to_thread(list_sessions, store)

    @app.get("/api/sessions/{session_id}")
    @guarded
    async def session(session_id: int) -> Any:
        from teachrl.storage.sessions import load_session

        return await asyncio.to_thread(load_session, session_id, store)

    @app.websocket("/ws")
    async def websocket(ws: WebSocket) -> None:
        await ws.accept()
        client = Client()
        console.hub.add(client)
        sender = asyncio.create_task(_send_loop(ws, client, console))
        try:
            await ws.send_json(console.hello())
            if console.hub.latest_frame is not None:
                await ws.send_bytes(console.hub.latest_frame)
            await _receive_loop(ws, client, console)
        except (WebSocketDisconnect, RuntimeError):
            pass
        finally:
            console.hub.remove(client)
            sender.cancel()
            with contextlib.suppress(BaseException):
                await sender

    return TokenGuard(app, token)


async def _send_loop(ws: Any, client: Client, console: Console) -> None:
    """Messages in order, and the newest picture whenever there is one the tab has not had."""
    seen = console.hub.frame_seq
    messages = asyncio.ensure_future(client.messages.get())
    frames = asyncio.ensure_future(client.frame_ready.wait())
    try:
        while True:
            done, _ = await asyncio.wait({messages, frames}, return_when=asyncio.FIRST_COMPLETED)
            if client.overflowed:
                await ws.close(code=1013)  # too far behind: reconnect and catch up
                return
            if messages in done:
                await ws.send_json(messages.result())
                messages = asyncio.ensure_future(client.messages.get())
            if frames in done:
                client.frame_ready.clear()
                frames = asyncio.ensure_future(client.frame_ready.wait())
                jpeg, seq = console.hub.latest_frame, console.hub.frame_seq
                if jpeg is not None and seq != seen:
                    seen = seq
                    await ws.send_bytes(jpeg)
                    client.frames_sent += 1
    finally:
        messages.cancel()
        frames.cancel()


async def _receive_loop(ws: Any, client: Client, console: Console) -> None:
    """Messages from the tab: JSON commands, and push-to-talk PCM between ``ptt`` start/end."""
    talking: bytearray | None = None
    while True:
        message = await ws.receive()
        if message["type"] == "websocket.disconnect":
            return
        try:
            if message.get("bytes") is not None:
                if talking is None:
                    raise BadMessage("audio outside push-to-talk")
                talking += message["bytes"]
                if len(talking) > console.hearing.max_pcm_bytes:
                    talking = None
                    raise BadMessage(
                        f"push-to-talk is limited to {console.hearing.max_seconds:g} s; "
                        "release and speak again"
                    )
                continue
            data = _object(message.get("text") or "")
            kind = data.get("type")
            if kind == "ptt":
                state = data.get("state")
                if state == "start":
                    talking = bytearray()
                elif state == "end" and talking is not None:
                    pcm, talking = bytes(talking), None
                    await console.hear(pcm[: len(pcm) - len(pcm) % 2])
                elif state == "end":
                    raise BadMessage("push-to-talk ended without starting")
                else:
                    raise BadMessage("'state' of ptt must be start or end")
            elif kind == "say":
                console.say(data)
            elif kind == "answer":
                console.answer(data)
            elif kind == "control":
                console.control(data)
            elif kind == "demos":
                await console.demos(data)
            elif kind == "ping":
                await ws.send_json({"type": "pong", "t": data.get("t")})
            else:
                raise BadMessage(f"unknown message type {kind!r}")
        except (BadMessage, UserError) as exc:
            client.push({"type": "error", "message": str(exc)})
