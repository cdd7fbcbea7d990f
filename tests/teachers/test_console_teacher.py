"""The console teacher: phrases queued from other threads, polled by the loop, questions."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from teachrl.core.relational import RState, parse_atom
from teachrl.storage.vocabulary import load_vocabulary
from teachrl.tasks import get_task
from teachrl.teachers import make_teacher
from teachrl.teachers.console import ConsoleTeacher, UnknownPhrase
from teachrl.teachers.protocol import FeedbackSource, StepView


def _view(time_: float = 5.0) -> StepView:
    return StepView(0, 3, time_, {}, RState(()), None, 0.0)


def test_phrases_are_validated_queued_and_dated_back() -> None:
    teacher = ConsoleTeacher(load_vocabulary())
    assert isinstance(teacher, FeedbackSource)
    teacher.say("Good!", "button")
    teacher.say("w", "key")  # the key bound to "forward"
    with pytest.raises(UnknownPhrase, match="'fly' is not in the vocabulary"):
        teacher.say("fly", "typed")
    with pytest.raises(UnknownPhrase):
        teacher.say("x" * 500)
    with pytest.raises(UnknownPhrase):
        teacher.say("good", "telepathy")
    time.sleep(0.2)
    events = teacher.poll(_view(5.0))
    assert [e.meaning.phrase for e in events if e.meaning] == ["good", "forward"]
    assert all(4.5 < e.time < 4.85 for e in events)  # dated back by the 0.2 s waited
    assert events[0].extra["input"] == "button" and events[0].source == "console"
    assert teacher.poll(_view()) == []


def test_a_question_waits_for_a_click_and_keeps_other_feedback() -> None:
    teacher = ConsoleTeacher(load_vocabulary(), ask_timeout=10.0)
    up, left = parse_atom("move(up)"), parse_atom("move(left)")
    asked: list[object] = []
    teacher.on_ask = asked.append

    def page() -> None:
        while teacher.question is None:
            time.sleep(0.01)
        teacher.say("good", "button")
        with pytest.raises(UnknownPhrase):
            teacher.answer(teacher.question.id, parse_atom("grab"))  # not offered
        teacher.answer(teacher.question.id, left)

    thread = threading.Thread(target=page)
    thread.start()
    started = time.monotonic()
    assert teacher.ask(_view(), [up, left]) == left
    thread.join()
    assert time.monotonic() - started < 5
    assert teacher.question is None and asked[-1] is None and asked[0] is not None
    assert teacher.last_answer is not None and teacher.last_answer.answer == left
    held = teacher.poll(_view())
    assert [e.text for e in held] == ["good"]


def test_a_spoken_or_typed_command_answers_and_a_silence_times_out() -> None:
    teacher = ConsoleTeacher(load_vocabulary(), ask_timeout=0.3)
    up = parse_atom("move(up)")
    teacher.say("move upwards", "speech")
    assert teacher.ask(_view(), [up]) == up
    started = time.monotonic()
    assert teacher.ask(_view(), [up]) is None
    assert 0.25 < time.monotonic() - started < 2.0
    with pytest.raises(UnknownPhrase):
        teacher.answer(1, up)  # no question open any more


def test_the_registry_builds_it() -> None:
    teacher = make_teacher(
        "console", get_task("pickplace"), np.random.default_rng(0), {"ask_timeout": 5}
    )
    assert isinstance(teacher, ConsoleTeacher) and teacher.ask_timeout == 5.0
