"""teach with several sources (the microphone and the keys): either answers the robot."""

from __future__ import annotations

import dataclasses

from teachrl.core.relational import Atom, RState
from teachrl.session.loop import StepReport
from teachrl.session.panels import TeachView
from teachrl.session.terminal import _Watched
from teachrl.storage.vocabulary import load_vocabulary
from teachrl.tasks import get_task
from teachrl.teachers.protocol import BaseFeedbackSource, FeedbackEvent, StepView

VOCAB = load_vocabulary()
UP, LEFT = Atom("move", ("up",)), Atom("move", ("left",))


class Saying(BaseFeedbackSource):
    """Gives its phrases on its n-th poll (a microphone that hears them late, or keys)."""

    def __init__(self, name: str, script: dict[int, list[str]]) -> None:
        self.name, self.script, self.polls = name, script, 0

    def poll(self, view: StepView) -> list[FeedbackEvent]:
        self.polls += 1
        return [
            FeedbackEvent(view.time, p, VOCAB.lookup(p), self.name)
            for p in self.script.get(self.polls, [])
        ]


def watched(*sources: BaseFeedbackSource, timeout: float | None = 5.0) -> _Watched:
    task = get_task("pickplace")
    w = _Watched(sources[0], TeachView(task, VOCAB, 1, lambda: None), lambda: None, timeout)
    w.extra.extend(sources[1:])
    return w


VIEW = StepView(0, 3, 1.5, None, RState.of([]), None, 0.0)  # type: ignore[arg-type]


def test_a_spoken_or_typed_command_answers_and_the_rest_is_held() -> None:
    voice = Saying("speech", {2: ["good", "left"]})
    keys = Saying("keyboard", {1: ["excellent"]})
    w = watched(voice, keys)
    assert w.holds_while_asking
    assert w.ask(VIEW, [UP, LEFT]) == LEFT
    assert w.last_answer is not None and w.last_answer.text == "left"
    assert [e.text for e in w.poll(VIEW)] == ["excellent", "good"]  # then taken by the loop
    s = RState.of([])
    report = StepReport(0, 3, 1.5, s, None, "asked", None, 0, 0, s, False, False, decided=True)
    recorded = report.with_answer(w.last_answer)
    assert [e.text for e in recorded.events] == ["left"] and recorded.events[0].extra["answer"]
    assert report.with_answer(None) is report
    going_on = dataclasses.replace(report, step=4, decided=False)  # the answered r-step goes on
    assert going_on.with_answer(w.last_answer) is going_on


def test_a_command_the_robot_may_not_take_is_dropped_and_stop_ends_the_question() -> None:
    import time

    w = watched(Saying("speech", {1: ["up"], 2: ["stop"]}), Saying("keyboard", {}), timeout=30.0)
    start = time.monotonic()
    assert w.ask(VIEW, [LEFT]) is None
    assert time.monotonic() - start < 5.0  # "stop" ended the question, not the timeout
    assert w.last_answer is None
    assert [e.text for e in w.poll(VIEW)] == ["stop"]  # "up" was no answer, and is dropped


def test_no_answer_in_time_lets_the_robot_guess() -> None:
    import time

    w = watched(Saying("speech", {}), Saying("keyboard", {}), timeout=0.2)
    start = time.monotonic()
    assert w.ask(VIEW, [UP]) is None
    assert 0.2 <= time.monotonic() - start < 2.0  # it waited the timeout, then guessed


def test_keys_the_waiting_robot_cannot_take_are_shown_refused_at_once() -> None:
    """While the robot asks, a key for an r-action that cannot apply is shown refused when it
    is pressed, not as a command (the screen looked as if the robot had hung), and then the
    loop records it refused."""
    import time

    from teachrl.session.panels import describe_event
    from teachrl.teachers.keyboard import KeyboardTeacher, Keystroke

    shown: list[str] = []
    keys = KeyboardTeacher(VOCAB, on_heard=lambda e: shown.append(describe_event(e).plain))
    keys.ask_timeout = 5.0
    for text in ("up", "left"):
        keys._keys.put(Keystroke(text, "typed", time.monotonic()))
    assert keys.ask(VIEW, [LEFT]) == LEFT
    assert shown == [
        "'up' refused: move(up) cannot apply in this r-state",
        "'left' -> command move(left)",
    ]
    (refused,) = keys.take_not_answers()
    assert refused.text == "up" and refused.extra["refused"]


def test_a_simulated_teacher_s_stated_answer_time_passes_through_the_terminal() -> None:
    """The loop counts a source's ``last_latency`` as the robot's wait; wrapped for the terminal,
    a simulated teacher's stated decision time still reaches it (it was dropped, and the loop
    counted the call's wall time, about 0 s, instead)."""

    class Deciding(Saying):
        last_latency: float | None = None

        def ask(self, view: StepView, options: list[Atom]) -> Atom | None:
            self.last_latency = 1.25
            return options[0]

    alone = watched(Deciding("simulated", {}))
    assert alone.last_latency is None
    assert alone.ask(VIEW, [UP]) == UP
    assert alone.last_latency == 1.25
    # With the keys beside it, the question is answered in real time: the loop measures it.
    assert watched(Deciding("simulated", {}), Saying("keyboard", {})).last_latency is None


def test_a_microphone_that_stops_mid_session_is_said_once_and_the_keys_go_on() -> None:
    """Its thread kept the error to itself: the person spoke on, and nothing was heard."""
    from teachrl.speech.microphone import microphone_stopped
    from teachrl.teachers.speech import SpeechTeacher

    def unplugged():  # type: ignore[no-untyped-def]
        yield bytes(3200)
        raise microphone_stopped("sox rec ended (device unplugged)")

    voice = SpeechTeacher(VOCAB, audio_source=unplugged())
    voice.open()
    voice.wait(timeout=10)
    keys = Saying("keyboard", {2: ["good"]})
    w = watched(voice, keys)
    assert w.poll(VIEW) == []
    (said,) = [line.plain for line in w.view.heard]
    assert said == (
        "the microphone stopped: sox rec ended (device unplugged); connect it again and start "
        "again (the keys still work)"
    )
    assert [e.text for e in w.poll(VIEW)] == ["good"]  # the keys teach on
    assert len(w.view.heard) == 1  # said once
    voice.close()
