"""The keyboard teacher: keys and typed words become events; unknown words never crash."""

from __future__ import annotations

import os
import threading
import time

import numpy as np
import pytest

from teachrl.core.relational import Atom, RState
from teachrl.core.vocabulary import MeaningKind
from teachrl.errors import UserError
from teachrl.storage.vocabulary import load_vocabulary
from teachrl.tasks import get_task
from teachrl.teachers import make_teacher
from teachrl.teachers.keyboard import KeyboardTeacher, KeyDecoder
from teachrl.teachers.protocol import StepView

VOCAB = load_vocabulary()
OPTIONS = [a.atom for a in get_task("pickplace").actions]


def view(time_: float = 1.0) -> StepView:
    return StepView(0, 25, time_, {}, RState(()), None, 0.0)


def test_bound_keys_act_at_once_and_words_need_enter() -> None:
    d = KeyDecoder(VOCAB)
    assert [(k.text, k.how) for k in d.feed("w+")] == [("w", "key"), ("+", "key")]
    assert d.feed("/very gx") == [] and d.buffer == "very gx"
    assert d.feed("\x7food\r")[0].text == "very good"  # backspace edits
    assert d.buffer is None
    # Unbound letters start a word; Esc cancels one; empty lines are nothing.
    assert [k.text for k in d.feed("bad\n")] == ["bad"]
    assert d.feed("/nonsense\x1b\r\r") == []
    assert [k.text for k in d.line("x\n")] == ["x"] and d.line("x\n")[0].how == "key"
    assert d.line("  \n") == []


def test_events_carry_meanings_and_unknown_words_have_none() -> None:
    heard = []
    kb = KeyboardTeacher(VOCAB, on_heard=heard.append)
    kb.type("w/blorp\r:not that way\rE")
    events = kb.poll(view())
    assert [e.text for e in events] == ["w", "blorp", "not that way", "E"]
    assert events[0].meaning.command == Atom("move", ("front",))
    assert events[1].meaning is None
    assert events[2].meaning.reward == -10 and events[3].meaning.reward == 50
    assert heard == events
    assert kb.poll(view()) == []


def test_events_are_dated_back_to_the_key_press() -> None:
    kb = KeyboardTeacher(VOCAB, time_scale=0.25)
    kb.type("+")
    time.sleep(0.4)
    (event,) = kb.poll(view(2.0))
    # 0.4 s of wall time at a quarter of real time is 0.1 s of robot time.
    assert 1.88 < event.time < 1.91


def test_reads_a_pipe_in_the_background_without_blocking() -> None:
    r, w = os.pipe()
    with os.fdopen(r) as stream:
        kb = KeyboardTeacher(VOCAB, stream=stream)
        kb.open()
        try:
            start = time.monotonic()
            assert kb.poll(view()) == []
            assert time.monotonic() - start < 0.05  # never blocks
            os.write(w, b"d\nmove upwards\nwhat now\n")
            deadline = time.monotonic() + 2
            events = []
            while len(events) < 3 and time.monotonic() < deadline:
                events += kb.poll(view())
                time.sleep(0.01)
            assert [e.text for e in events] == ["d", "move upwards", "what now"]
            assert events[1].meaning.command == Atom("move", ("up",))
            assert events[2].meaning is None
        finally:
            kb.close()
            os.close(w)


def test_asking_waits_for_a_command_and_keeps_other_feedback() -> None:
    kb = KeyboardTeacher(VOCAB, ask_timeout=2.0)
    threading.Timer(0.1, kb.type, args=("+/huh\rc",)).start()
    assert kb.ask(view(), OPTIONS) == Atom("grasp")
    kept = kb.poll(view())
    assert [e.text for e in kept] == ["+", "huh"]
    assert kept[0].meaning.kind is MeaningKind.QUALIFIER and kept[1].meaning is None


def test_asking_gives_up_on_stop_or_timeout() -> None:
    kb = KeyboardTeacher(VOCAB, ask_timeout=0.2)
    start = time.monotonic()
    assert kb.ask(view(), OPTIONS) is None
    assert time.monotonic() - start < 1.0
    kb.ask_timeout = 30.0  # "stop" ends the question at once, not at the timeout
    kb.type("x")
    start = time.monotonic()
    assert kb.ask(view(), OPTIONS) is None
    assert time.monotonic() - start < 5.0
    assert [e.meaning.control for e in kb.poll(view())] == ["stop"]  # the loop still stops


def test_registry_builds_it_and_checks_options() -> None:
    task = get_task("pickplace")
    kb = make_teacher("keyboard", task, np.random.default_rng(0), {"time_scale": 0.5})
    assert isinstance(kb, KeyboardTeacher) and kb.time_scale == 0.5
    with pytest.raises(UserError, match="unknown option"):
        make_teacher("keyboard", task, np.random.default_rng(0), {"colour": "red"})
