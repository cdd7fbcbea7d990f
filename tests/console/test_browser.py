"""The console in a real browser: Debian's chromium, headless, driven by Playwright."""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from teachrl.storage.datasets import load_demonstrations

pytest.importorskip("playwright")


def _outcome(page: Any, given_text: str, timeout: float = 15_000) -> str:
    """Wait until the timeline shows what became of the newest entry saying ``given_text``."""
    selector = (
        f"#timeline li[data-outcome]:not([data-outcome='queued']):has-text(\"'{given_text}'\")"
    )
    page.wait_for_selector(selector, timeout=timeout)
    return str(page.locator(selector).first.get_attribute("data-outcome"))


def test_clicks_and_keys_reach_the_session_record(tmp_path: Path, browser: Any, kit: Any) -> None:
    with kit.served(tmp_path) as server:
        page = browser.new_page()
        page.goto(server.url)
        page.wait_for_selector("#qualifiers button[data-phrase='good']")
        page.wait_for_function("Number(document.getElementById('view').dataset.frames) > 0")
        page.click("#qualifiers button[data-phrase='good']")
        page.click("#commands button[data-phrase='up']")
        page.locator("body").press("-")  # the vocabulary's key for "bad"
        page.fill("#text", "excellent")
        page.press("#text", "Enter")
        assert _outcome(page, "good") == "reward"
        assert _outcome(page, "up") in ("command", "refused", "answer")
        assert _outcome(page, "-") == "reward"
        assert _outcome(page, "excellent") == "reward"
        # Shown as applied only once it is in the record: read it now, without waiting.
        record = {(e["text"], e["extra"]["input"]): e for e in kit.events(server)}
        assert record[("good", "button")]["kind"] == "qualifier"
        assert record[("good", "button")]["reward"] > 0
        assert record[("up", "button")]["kind"] == "command"  # a command, or an answer
        assert record[("-", "key")]["phrase"] == "bad"
        assert record[("-", "key")]["reward"] < 0
        assert record[("excellent", "typed")]["source"] == "console"
        # An unknown phrase is an error to this tab and nothing is recorded.
        page.fill("#text", "fly to the moon")
        page.press("#text", "Enter")
        page.wait_for_selector("#error:has-text('not in the vocabulary')")
        assert not any(e["text"] == "fly to the moon" for e in kit.events(server))
        kit.shot(page, "console-teaching")
        # A second tab catches up: the timeline so far, and pictures.
        other = browser.new_page()
        other.goto(server.url)
        other.wait_for_selector("#timeline li[data-outcome='reward']:has-text(\"'good'\")")
        other.wait_for_function("Number(document.getElementById('view').dataset.frames) > 0")
        # The tabs close; the robot goes on learning.
        page.close()
        other.close()
        before = server.worker.state()["robot_time"]
        deadline = time.monotonic() + 8.0
        while server.worker.state()["robot_time"] <= before and time.monotonic() < deadline:
            time.sleep(0.1)
        assert server.worker.state()["robot_time"] > before


def test_the_question_is_answered_by_a_click(tmp_path: Path, browser: Any, kit: Any) -> None:
    # Knowing nothing, the robot asks in its first r-state and waits for the answer.
    with kit.served(tmp_path, demos=0, ask_timeout=60.0) as server:
        page = browser.new_page()
        page.goto(server.url)
        page.wait_for_selector("#question:not([hidden]) #options button")
        options = page.locator("#options button").all_inner_texts()
        assert options == server.worker.state()["question"]["options"]
        time.sleep(1.0)  # the robot stands still meanwhile
        kit.shot(page, "console-question")
        choice = options[0]
        page.click(f"#options button[data-action='{choice}']")
        page.wait_for_selector(f"#timeline li[data-outcome='answer']:has-text('{choice}')")
        session = server.worker.session
        assert session is not None
        # The wait was robot time, counted as an answer.
        assert session.report().waits.get("answer", 0.0) >= 1.0 or session.episode > 0
        table = server.worker.learner.table
        assert any(str(a.atom) == choice for s in table.states() for a in table.actions(s))


def _frame(page: Any) -> dict[str, Any]:
    raw = json.loads(page.get_attribute("#view", "data-frame") or "{}")
    return {k: np.asarray(v, dtype=float) if isinstance(v, list) else v for k, v in raw.items()}


def test_a_demonstration_recorded_and_learned_from(tmp_path: Path, browser: Any, kit: Any) -> None:
    with kit.served(tmp_path, demos=0, ask_timeout=0.2) as server:
        task, vocabulary = server.worker.task, server.worker.vocabulary
        page = browser.new_page()
        page.goto(server.url)
        page.wait_for_selector("#demo-record")
        page.click("#demo-record")
        page.wait_for_selector("#demo-status[data-steps='0']")
        kept = False
        for n in range(120):  # teleoperation: the expert's move, clicked, one step a click
            atom = task.expert(_frame(page))
            phrase = vocabulary.commands_for(atom)[0].phrase
            page.click(f"#commands button[data-phrase='{phrase}']")
            page.wait_for_function(
                f"(document.getElementById('demo-status').dataset.steps|0) > {n}"
                " || (document.getElementById('demo-status').dataset.count|0) > 0"
            )
            if page.get_attribute("#demo-status", "data-count") == "1":
                kept = True
                break
        assert kept, "the demonstration did not end"
        assert server.worker.demonstrations[0].meta["success"]
        # Every click is shown as what it became, none left "queued" (they all stayed so).
        page.wait_for_selector("#timeline li:has-text('demonstrated move(')")
        assert not page.query_selector_all("#timeline li[data-outcome='queued']")
        kit.shot(page, "console-demonstration")
        page.click("#demo-save")
        page.wait_for_selector("#demo-status:has-text('saved 1')")
        saved = Path(page.inner_text("#demo-status").split(" to ", 1)[1])
        traces = load_demonstrations(saved)
        assert len(traces) == 1
        assert len(traces[0].actions) == len(server.worker.demonstrations[0].actions)
        before = server.worker.learner.table.size
        page.click("#demo-learn")
        page.wait_for_selector("#demo-status:has-text('learned from 1')")
        assert server.worker.learner.table.size > before
        shown = [
            e.shown
            for s in server.worker.learner.table.states()
            for e in (
                server.worker.learner.table.entry(s, a)
                for a in server.worker.learner.table.actions(s)
            )
            if e is not None
        ]
        assert sum(shown) >= 3
        page.click("#demo-done")
        page.wait_for_function("!document.body.classList.contains('demo')")


def test_push_to_talk_is_heard_and_applied(tmp_path: Path, playwright_sync: Any, kit: Any) -> None:
    pytest.importorskip("pocketsphinx")
    wav = kit.spoken_wav("excellent", tmp_path / "excellent.wav")
    context = kit.launch(
        playwright_sync,
        tmp_path / "profile",
        [
            "--use-fake-device-for-media-stream",
            "--use-fake-ui-for-media-stream",
            f"--use-file-for-fake-audio-capture={wav}",
        ],
    )
    try:
        with kit.served(tmp_path) as server:
            page = context.new_page()
            page.goto(server.url)
            page.wait_for_selector("#qualifiers button")
            page.locator("body").focus()
            page.keyboard.down("`")  # hold to talk
            page.wait_for_selector("#ptt.talking")
            # The file is 1.8 s and the fake microphone loops it from wherever capture began:
            # hold for two loops, so that one whole "excellent" lies inside what was sent.
            time.sleep(3.8)
            page.keyboard.up("`")
            page.wait_for_selector(
                "#heard li[data-accepted='1']:has-text('excellent')", timeout=30_000
            )
            assert _outcome(page, "excellent", timeout=20_000) == "reward"
            spoken = [e for e in kit.events(server) if e["extra"]["input"] == "speech"]
            assert spoken and spoken[0]["phrase"] == "excellent" and spoken[0]["reward"] > 0
            assert 0 < spoken[0]["confidence"] <= 1
            kit.shot(page, "console-speech")
    finally:
        context.close()


def test_the_page_refuses_a_missing_token(tmp_path: Path, browser: Any, kit: Any) -> None:
    with kit.served(tmp_path) as server:
        page = browser.new_page()
        base = server.url.split("/?")[0]
        response = page.goto(base + "/")
        assert response is not None and response.status == 401
        assert "token" in page.inner_text("body")
        wrong = page.goto(base + "/?token=not-the-token")
        assert wrong is not None and wrong.status == 401
        # The websocket too: it never opens without the token.
        page.goto(server.url)
        opened = page.evaluate(
            """() => new Promise((done) => {
                const ws = new WebSocket(`ws://${location.host}/ws`);
                ws.onopen = () => done(true); ws.onerror = () => done(false);
            })"""
        )
        assert opened is False
        assert not kit.events(server)


def test_fetch_is_watched_live(tmp_path: Path, browser: Any, kit: Any) -> None:
    pytest.importorskip("gymnasium_robotics")
    with kit.served(tmp_path, env="fetch", speed=1.0, ask_timeout=0.5) as server:
        page = browser.new_page()
        page.goto(server.url)
        page.wait_for_function("Number(document.getElementById('view').dataset.frames) > 5")
        size = page.evaluate(
            "() => [document.getElementById('view').naturalWidth,"
            " document.getElementById('view').naturalHeight]"
        )
        assert size == [320, 240]  # MuJoCo's offscreen picture of the arm
        page.click("#qualifiers button[data-phrase='good']")
        assert _outcome(page, "good") == "reward"
        kit.shot(page, "console-fetch")


def test_navigation_top_view_is_watched_live(tmp_path: Path, browser: Any, kit: Any) -> None:
    pytest.importorskip("irsim")
    with kit.served(tmp_path, task="navigation", demos=1, ask_timeout=0.3) as server:
        assert server.worker.env_name == "irsim"  # the task's own robot environment
        page = browser.new_page()
        page.goto(server.url)
        # The navigation vocabulary's buttons, and pictures that keep coming while it drives.
        page.wait_for_selector("#commands button")
        page.wait_for_function("Number(document.getElementById('view').dataset.frames) > 2")
        size = page.evaluate(
            "() => [document.getElementById('view').naturalWidth,"
            " document.getElementById('view').naturalHeight]"
        )
        assert size == [360, 360]  # the task's top view, as its videos show it
        state = page.evaluate("() => JSON.parse(document.getElementById('view').dataset.frame)")
        assert len(state["ranges"]) == 181 and "_doors" not in state
        kit.shot(page, "console-navigation")


def test_a_task_that_cannot_draw_says_so_where_its_picture_would_be(
    tmp_path: Path, browser: Any, kit: Any
) -> None:
    import importlib.util

    corridor = Path(__file__).parents[2] / "examples" / "corridor_task.py"
    spec = importlib.util.spec_from_file_location("corridor_console", corridor)
    assert spec and spec.loader
    spec.loader.exec_module(importlib.util.module_from_spec(spec))  # registers "corridor"
    with kit.served(tmp_path, task="corridor", condition="rl-fb", demos=0) as server:
        page = browser.new_page()
        page.goto(server.url)
        page.wait_for_function("document.getElementById('view').alt.includes('cannot')")
        said = page.evaluate("() => document.getElementById('view').alt")
        assert "define draw(frame)" in said
        # A page opened after the failure is told too (the state keeps it).
        later = browser.new_page()
        later.goto(server.url)
        later.wait_for_function("document.getElementById('view').alt.includes('draw')")
