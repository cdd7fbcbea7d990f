"""The console's JSON API and websocket, without a browser: tokens, validation, audio, tabs."""

from __future__ import annotations

import json
import socket
import sqlite3
import subprocess
import tempfile
import time
from pathlib import Path
from typing import Any

import pytest

httpx = pytest.importorskip("httpx")
ws_client = pytest.importorskip("websockets.sync.client")


def _auth(server: Any) -> dict[str, str]:
    return {"Authorization": f"Bearer {server.token}"}


def test_every_route_needs_the_token(tmp_path: Path, kit: Any) -> None:
    with kit.served(tmp_path) as server:
        base = kit.base_url(server)
        for method, path in (
            ("GET", "/"),
            ("GET", "/static/console.js"),
            ("GET", "/api/state"),
            ("GET", "/api/policy"),
            ("GET", "/api/sessions"),
            ("POST", "/api/say"),
            ("POST", "/api/control"),
            ("POST", "/api/audio"),
        ):
            r = httpx.request(method, base + path, json={"text": "good"})
            assert r.status_code == 401, path
            assert "token" in r.json()["error"]
            wrong = httpx.request(method, base + path, headers={"Authorization": "Bearer nope"})
            assert wrong.status_code == 401, path
        assert httpx.get(base + "/api/state", params={"token": server.token}).status_code == 200
        assert httpx.get(base + "/api/state", headers=_auth(server)).status_code == 200
        with pytest.raises(Exception) as refused:
            ws_client.connect(base.replace("http", "ws") + "/ws", open_timeout=5)
        assert "401" in str(refused.value)
        time.sleep(0.3)
        assert not kit.events(server)  # nothing was applied
        # No CORS opening: another site's page gets no permission to read.
        r = httpx.get(
            base + "/api/state", headers={**_auth(server), "Origin": "http://evil.example"}
        )
        assert "access-control-allow-origin" not in r.headers


def test_messages_are_validated(tmp_path: Path, kit: Any) -> None:
    with kit.served(tmp_path) as server:
        base, auth = kit.base_url(server), _auth(server)
        r = httpx.post(base + "/api/say", headers=auth, json={"text": "fly away"})
        assert r.status_code == 400 and "'fly away' is not in the vocabulary" in r.json()["error"]
        for body in (b"[1, 2]", b"not json", json.dumps({"text": 3}).encode()):
            r = httpx.post(base + "/api/say", headers=auth, content=body)
            assert r.status_code == 400, body
        r = httpx.post(base + "/api/say", headers=auth, content=b'{"text": "' + b"a" * 9000 + b'"}')
        assert r.status_code == 413
        r = httpx.post(base + "/api/control", headers=auth, json={"action": "explode"})
        assert r.status_code == 400
        r = httpx.post(base + "/api/control", headers=auth, json={"action": "speed", "speed": 1e9})
        assert r.status_code == 400
        r = httpx.post(base + "/api/answer", headers=auth, json={"question": 99, "action": "x"})
        assert r.status_code == 400
        r = httpx.post(base + "/api/audio", headers=auth, content=b"RIFFnot a wav at all")
        assert r.status_code == 400
        broken = b"RIFF\x24\x00\x00\x00WAVEfmt " + b"\x00" * 20  # a header, then nothing
        r = httpx.post(base + "/api/audio", headers=auth, content=broken)
        assert r.status_code == 400 and "the recording" in r.text, r.text
        assert tempfile.gettempdir() not in r.text  # not the server's own file
        # Bad websocket messages are errors to that client; the session goes on.
        with ws_client.connect(base.replace("http", "ws") + f"/ws?token={server.token}") as ws:
            hello = json.loads(ws.recv(timeout=10))
            assert hello["type"] == "hello" and hello["vocabulary"]
            ws.send("{not json")
            ws.send(json.dumps({"type": "teleport"}))
            ws.send(b"\x00\x01")  # audio outside push-to-talk
            ws.send(json.dumps({"type": "say", "text": "good", "input": "button"}))
            errors, queued = [], None
            deadline = time.monotonic() + 10
            while (len(errors) < 3 or queued is None) and time.monotonic() < deadline:
                message = ws.recv(timeout=10)
                if isinstance(message, bytes):
                    continue
                m = json.loads(message)
                if m["type"] == "error":
                    errors.append(m["message"])
                elif m["type"] == "queued":
                    queued = m
            assert len(errors) == 3 and queued is not None and queued["text"] == "good"
        r = httpx.get(base + "/api/state", headers=auth)
        assert r.status_code == 200 and r.json()["error"] is None


def test_the_api_teaches_and_reports(tmp_path: Path, kit: Any) -> None:
    with kit.served(tmp_path, ask_timeout=0.1) as server:
        base, auth = kit.base_url(server), _auth(server)
        r = httpx.post(base + "/api/say", headers=auth, json={"text": "Good!"})
        assert r.status_code == 200 and r.json()["meaning"] == "qualifier +10"
        deadline = time.monotonic() + 10
        while not kit.events(server) and time.monotonic() < deadline:
            time.sleep(0.05)
        (event,) = kit.events(server)
        assert event["phrase"] == "good" and event["extra"]["input"] == "api"
        r = httpx.post(base + "/api/control", headers=auth, json={"action": "pause"})
        assert r.json()["paused"] is True
        time.sleep(0.3)
        paused_at = httpx.get(base + "/api/state", headers=auth).json()
        time.sleep(0.6)
        still = httpx.get(base + "/api/state", headers=auth).json()
        assert still["step"] == paused_at["step"] and still["episode"] == paused_at["episode"]
        assert server.worker.session is not None  # the r-state the robot is in, not the last one
        assert still["rstate"] == str(server.worker.session.rstate)
        httpx.post(base + "/api/control", headers=auth, json={"action": "step"})
        time.sleep(0.5)
        assert httpx.get(base + "/api/state", headers=auth).json()["step"] != still["step"]
        assert server.worker.session is not None
        assert server.worker.session.report().waits.get("pause", 0.0) >= 0.5  # robot time
        httpx.post(base + "/api/control", headers=auth, json={"action": "resume"})
        policy = httpx.get(base + "/api/policy", headers=auth)
        assert policy.status_code == 200 and "attachment" in policy.headers["content-disposition"]
        document = policy.json()
        assert document["format"] == "teachrl-policy" and document["table"]["states"]
        rules = httpx.get(base + "/api/rules", headers=auth).json()
        assert rules and rules[0]["rule"].startswith("If ")
        sessions = httpx.get(base + "/api/sessions", headers=auth).json()
        assert sessions[0]["id"] == server.worker.session_id
        detail = httpx.get(base + f"/api/sessions/{server.worker.session_id}", headers=auth)
        assert detail.json()["events"][0]["text"] == "Good!"
        # A session that is not there is a 404; an id SQLite cannot hold, a 400 (it was a 500).
        for sid, status in ((10**6, 404), (10**23, 400), (-1, 400)):
            r = httpx.get(base + f"/api/sessions/{sid}", headers=auth)
            assert r.status_code == status and "session" in r.json()["error"], (sid, r.text)


def test_a_recording_is_heard_as_teachrl_hear_does(tmp_path: Path, kit: Any) -> None:
    pytest.importorskip("pocketsphinx")
    wav = kit.spoken_wav("not like that", tmp_path / "not-like-that.wav")
    with kit.served(tmp_path) as server:
        base, auth = kit.base_url(server), _auth(server)
        r = httpx.post(base + "/api/audio", headers=auth, content=wav.read_bytes(), timeout=60)
        assert r.status_code == 200, r.text
        heard = r.json()
        for key in ("text", "kind", "reward", "confidence", "best", "nbest", "loudness"):
            assert key in heard
        assert heard["text"] == "not like that" and heard["reward"] < 0
        assert heard["applied"] is not None
        deadline = time.monotonic() + 10
        while not kit.events(server) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert kit.events(server)[0]["extra"]["input"] == "speech"
        # A hum is heard as nothing: reported (greyed on the page), not applied.
        hum = tmp_path / "hum.wav"
        subprocess.run(
            [
                "sox",
                "-n",
                "-r",
                "16000",
                "-c",
                "1",
                "-b",
                "16",
                str(hum),
                "synth",
                "1",
                "sine",
                "120",
                "vol",
                "0.05",
            ],
            check=True,
        )
        r = httpx.post(base + "/api/audio", headers=auth, content=hum.read_bytes(), timeout=60)
        assert r.status_code == 200 and r.json()["text"] is None and r.json()["applied"] is None
        # A long recording is cut into utterances, as `teachrl hear` cuts it: one is heard
        # (decoded whole, it was one empty result), several are refused (one is applied).
        import numpy as np

        from teachrl.speech.audio import resample, write_wav
        from teachrl.speech.corpus import speech_stream, synthesize

        rng = np.random.default_rng(0)
        for phrases, gap in ((["stop"], 3.0), (["stop", "good", "terrible"], 1.5)):
            clips = [resample(a.samples, a.rate, 16000) for a in map(synthesize, phrases)]
            samples, _ = speech_stream(clips, 16000, rng, gap=gap)
            assert len(samples) > 5 * 16000
            long = tmp_path / "long.wav"
            write_wav(long, samples, 16000)
            r = httpx.post(base + "/api/audio", headers=auth, content=long.read_bytes(), timeout=60)
            if len(phrases) == 1:
                assert r.status_code == 200 and r.json()["text"] == "stop", r.text
            else:
                assert r.status_code == 400 and "holds 3 utterances" in r.text, r.text
        too_big = b"RIFF" + b"\x00" * 4 + b"WAVE" + b"\x00" * (5 * 1024 * 1024)
        r = httpx.post(base + "/api/audio", headers=auth, content=too_big, timeout=60)
        assert r.status_code == 413


def serve_until_interrupted(*args: str) -> subprocess.CompletedProcess[str]:
    """Run ``teachrl console ARGS`` (no browser, any port, a known token) until its URL is
    printed, check its API answers, stop it with Ctrl-C; what it said, and its exit code."""
    import os
    import signal
    import sys

    process = subprocess.Popen(
        [sys.executable, "-c", "from teachrl.cli import main; main()", "console",
         "--no-browser", "--port", "0", "--token", "a-test-token", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={
            **os.environ,
            "PYTHONPATH": str(Path(__file__).parents[2] / "src"),
            "PYTHONUNBUFFERED": "1",
        },
        # A shell's background job ignores SIGINT and the child would inherit it.
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )  # fmt: skip
    try:
        assert process.stdout is not None
        line = process.stdout.readline()
        assert line.startswith("teachrl console: http://127.0.0.1:"), line
        url = line.split(": ", 1)[1].strip()
        assert url.endswith("/?token=a-test-token")
        base = url.split("/?")[0]
        state = httpx.get(base + "/api/state", headers={"Authorization": "Bearer a-test-token"})
        assert state.status_code == 200 and state.json()["env"] == "kinematic"
        assert httpx.get(base + "/api/state").status_code == 401
    finally:
        process.send_signal(signal.SIGINT)
        out, err = process.communicate(timeout=30)
    return subprocess.CompletedProcess(process.args, process.returncode, out, err)


def test_the_command_serves_until_interrupted(tmp_path: Path) -> None:
    store = tmp_path / "s.sqlite"
    done = serve_until_interrupted("--store", str(store), "--out", str(tmp_path / "p.json"))
    assert done.returncode == 0, done.stderr
    assert "session 1 recorded" in done.stdout
    # The policy taught is kept in --out (it was lost with the process, unless downloaded).
    from teachrl.storage.policies import load_policy_file

    assert f"policy saved to {tmp_path / 'p.json'}" in done.stdout
    _, table, meta = load_policy_file(tmp_path / "p.json")
    assert len(table) > 0 and meta["taught_from"] == "teachrl console"


def test_a_console_that_keeps_nothing_says_so_when_stopped() -> None:
    """With --no-record and no --out, a stop printed nothing after the URL."""
    done = serve_until_interrupted("--no-record")
    assert done.returncode == 0, done.stderr
    last = done.stdout.strip().splitlines()[-1]
    assert last == "console stopped: nothing was kept (not recorded, and no --out policy)"


def test_the_command_refuses_bad_flags_in_one_line(tmp_path: Path) -> None:
    from typer.testing import CliRunner

    from teachrl.cli import app

    junk = tmp_path / "junk.npz"
    junk.write_text("junk")
    kept = tmp_path / "taught.json"  # a policy a console saved before
    kept.write_text("{}")
    taken = socket.socket()
    taken.bind(("127.0.0.1", 0))
    taken.listen()
    for flags, said in (
        (["--port", "70000"], "--port 70000"),
        (["--env", "moon"], "no environment 'moon'"),
        (["--condition", "magic"], "unknown condition 'magic'"),
        (["--token", "short"], "--token"),
        (["--host", "999.1.1.1"], "--host 999.1.1.1: not a host name or address"),
        (["--speaker", str(tmp_path)], "--speaker"),
        (["--speaker", str(junk)], "not a teachrl speaker profile"),
        (["--port", str(taken.getsockname()[1])], "the port is in use"),
        (["--out", str(kept)], "give it as --policy too"),
    ):
        result = CliRunner().invoke(app, ["console", "--no-browser", *flags])
        assert result.exit_code == 2, flags
        assert said in result.output and result.output.count("\n") == 1, result.output
    taken.close()


def test_a_console_without_a_record_writes_none(tmp_path: Path, kit: Any) -> None:
    with kit.served(tmp_path, record=False) as server:
        assert server.worker.session_id is None
        token = {"Authorization": f"Bearer {server.token}"}
        assert httpx.get(kit.base_url(server) + "/api/state", headers=token).status_code == 200
    assert not (tmp_path / "sessions.sqlite").exists()


def _episode_rows(server: Any) -> list[tuple[int, int, int]]:
    """(episode, steps, stopped) of every episode row of the server's session."""
    conn = sqlite3.connect(server.worker.config.store)
    try:
        return conn.execute(
            "SELECT episode, steps, stopped FROM episodes WHERE session_id = ?",
            (server.worker.session_id,),
        ).fetchall()
    finally:
        conn.close()


def _until(condition: Any, seconds: float = 20.0) -> None:
    deadline = time.monotonic() + seconds
    while not condition() and time.monotonic() < deadline:
        time.sleep(0.01)


def test_recording_a_demonstration_stops_the_episode_and_takes_the_next_command(
    tmp_path: Path, kit: Any
) -> None:
    # Without demonstrations every r-state is unseen, so the robot asks at once and waits.
    with kit.served(tmp_path, condition="rl-fb", ask_timeout=60.0) as server:
        worker = server.worker
        _until(lambda: worker.teacher.question is not None)
        assert worker.teacher.question is not None, "the robot never asked"
        left = worker.session.episode if worker.session else None
        # Said before the click (the question takes it in, and waits again), the click, and a
        # command at once after it, faster than a page could send it: the waiting question
        # receives it before it sees the click.
        worker.teacher.say("good", "typed")
        time.sleep(0.2)
        worker.begin_demonstration()
        worker.teacher.say("up", "typed")
        _until(lambda: worker.demo_steps >= 1 and bool(_episode_rows(server)))
        # The command drove the demonstration; it did not answer the episode's question.
        assert worker.demo_steps == 1
        assert worker._demo is not None  # the state shows where the demonstration is
        assert worker.state()["rstate"] == str(worker.task.predicates.rstate(worker._demo.frame))
        assert worker.teacher.question is None and worker.teacher.last_answer is None
        # The page's timeline is told what the queued "up" became (it stayed "queued").
        demo = [m for m in worker.hub.timeline if m.get("demo")]
        assert [(m["text"], m["outcome"], m["command"]) for m in demo] == [
            ("up", "demonstrated", "move(up)")
        ]
        ((episode, _, stopped),) = _episode_rows(server)
        assert (episode, stopped) == (left, 1), "the episode left behind has its row, stopped"
        events = kit.events(server)
        assert sorted(e["phrase"] for e in events) == ["good", "record a demonstration"]
        good = next(e for e in events if e["phrase"] == "good")
        assert good["reward"] is not None and good["reward"] > 0, good  # credited, not dropped
        assert worker.curve and worker.curve[-1]["stopped"] is True


def test_recording_while_paused_takes_no_step_more(tmp_path: Path, kit: Any) -> None:
    with kit.served(tmp_path, ask_timeout=0.05) as server:
        worker = server.worker
        _until(lambda: worker.last_step.get("step", 0) >= 3)
        worker.set_paused(True)
        time.sleep(0.3)  # the step in progress ends; then the robot stands still
        paused_at = worker.last_step["step"]
        worker.begin_demonstration()
        _until(lambda: bool(_episode_rows(server)))
        ((_, steps, stopped),) = _episode_rows(server)
        assert (steps, stopped) == (paused_at, 1)


def test_a_console_session_of_tamer_learns_from_judgements_and_never_asks(
    tmp_path: Path, kit: Any
) -> None:
    from teachrl.core.human_reward import TamerLearner

    # rl-fb with no demonstrations asks at once (above); TAMER has no such question.
    with kit.served(tmp_path, condition="tamer", demos=0, ask_timeout=60.0) as server:
        worker = server.worker
        assert isinstance(worker.learner, TamerLearner)
        _until(lambda: worker.session is not None and worker.session._ep.step >= 3)
        assert worker.teacher.question is None, "TAMER asked"
        worker.teacher.say("good", "typed")
        _until(lambda: bool(kit.events(server)))
        (good,) = kit.events(server)
        assert good["reward"] is not None and good["reward"] > 0, good


def test_a_spoken_answer_is_recorded_as_it_was_heard(tmp_path: Path, kit: Any) -> None:
    """The answer to the robot's question went into the record with confidence 1.0 and none
    of what the recognizer said of it (it was heard at 0.53)."""
    from teachrl.speech.recognizer import Recognition
    from teachrl.storage.vocabulary import load_vocabulary

    up = load_vocabulary().lookup("move upwards")
    heard = Recognition(
        "move upwards", up, 0.61, "move upwards", ("move upwards",), -20.0, 1.0, None, 0.8, 0.1
    )
    with kit.served(tmp_path, demos=0, ask_timeout=30.0) as server:
        deadline = time.monotonic() + 20  # with nothing shown, it asks in its first r-state
        while server.worker.teacher.question is None and time.monotonic() < deadline:
            time.sleep(0.05)
        assert server.worker.teacher.question is not None
        server.console.apply_heard(heard, "push-to-talk")
        while not kit.events(server) and time.monotonic() < deadline:
            time.sleep(0.05)
        (answer,) = kit.events(server)
    assert answer["extra"]["answer"] and answer["extra"]["input"] == "speech"
    assert answer["confidence"] == pytest.approx(0.61)
    assert answer["extra"]["nbest"] == ["move upwards"] and answer["extra"]["loudness"] == -20.0


def test_an_undo_on_the_timeline_shows_the_reward_it_took_back() -> None:
    from types import SimpleNamespace

    from teachrl.console.worker import event_outcomes
    from teachrl.core.shaping import Credit
    from teachrl.storage.vocabulary import load_vocabulary
    from teachrl.teachers.protocol import FeedbackEvent

    undo = FeedbackEvent(1.0, "undo", load_vocabulary().lookup("undo"), "web")
    report = SimpleNamespace(
        episode=0, step=3, events=[undo], credits=[Credit(0, -50.0)], refused=[]
    )
    (entry,) = event_outcomes(report, learning=True)
    assert (entry["outcome"], entry["reward"]) == ("undone", 50.0)


def test_a_speed_set_on_the_page_is_the_next_episodes(tmp_path: Path, kit: Any) -> None:
    with kit.served(tmp_path, speed=100.0, ask_timeout=0.05) as server:
        base, auth = kit.base_url(server), _auth(server)
        r = httpx.post(base + "/api/control", headers=auth, json={"action": "speed", "speed": 50})
        assert r.status_code == 200 and r.json()["speed"] == 50.0

        def speeds() -> set[float]:
            conn = sqlite3.connect(server.worker.config.store)
            try:
                rows = conn.execute(
                    "SELECT speed FROM episodes WHERE session_id = ?", (server.worker.session_id,)
                ).fetchall()
            finally:
                conn.close()
            return {s for (s,) in rows}

        _until(lambda: 50.0 in speeds(), 30.0)
        assert 50.0 in speeds(), speeds()


def test_pause_then_resume_and_a_large_websocket_message(tmp_path: Path, kit: Any) -> None:
    with kit.served(tmp_path) as server:
        base, auth = kit.base_url(server), _auth(server)
        control = base + "/api/control"
        assert httpx.post(control, headers=auth, json={"action": "pause"}).json()["paused"]
        assert not httpx.post(control, headers=auth, json={"action": "resume"}).json()["paused"]
        with ws_client.connect(base.replace("http", "ws") + f"/ws?token={server.token}") as ws:
            assert json.loads(ws.recv(timeout=10))["type"] == "hello"
            ws.send(
                json.dumps({"type": "say", "text": "good", "input": "button", "pad": "a" * 5000})
            )
            seen: list[dict[str, Any]] = []
            deadline = time.monotonic() + 5
            while time.monotonic() < deadline and not any(m["type"] == "error" for m in seen):
                try:
                    message = ws.recv(timeout=1)
                except TimeoutError:
                    continue
                if not isinstance(message, bytes):
                    seen.append(json.loads(message))
            errors = [m["message"] for m in seen if m["type"] == "error"]
            assert errors and "too large" in errors[0], seen
            assert not any(m["type"] == "queued" for m in seen)


def test_the_success_rate_is_of_every_episode(tmp_path: Path, kit: Any) -> None:
    with kit.served(tmp_path, start=False) as server:
        server.worker.curve.extend([{"success": True}] * 20 + [{"success": False}] * 20)
        state = server.worker.state()
        assert (state["success_rate"], state["recent_success_rate"]) == (0.5, 0.0)


@pytest.mark.filterwarnings("ignore::pytest.PytestUnhandledThreadExceptionWarning")
def test_a_console_an_error_stopped_is_listed_failed(tmp_path: Path, kit: Any) -> None:
    from teachrl.storage.sessions import list_sessions

    with kit.served(tmp_path, ask_timeout=0.05) as server:
        assert server.worker.session is not None

        def boom() -> None:
            raise RuntimeError("a broken robot")

        server.worker.session.step = boom  # type: ignore[method-assign]
        _until(lambda: server.worker.error is not None)
        assert server.worker.error is not None
    (row,) = list_sessions(tmp_path / "sessions.sqlite")
    assert row["status"] == "failed"
