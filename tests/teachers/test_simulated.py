"""The simulated teacher: its statistics match what the paper observed, and it is seeded."""

from __future__ import annotations

import itertools
import sys
import types
from typing import Any

import numpy as np
import pytest

from teachrl.core.relational import Atom, RAction, RState
from teachrl.core.vocabulary import MeaningKind
from teachrl.errors import UserError
from teachrl.storage.vocabulary import load_vocabulary
from teachrl.tasks import get_task
from teachrl.tasks.pickplace import predicates as P
from teachrl.teachers import make_teacher
from teachrl.teachers.protocol import FeedbackEvent, StepView
from teachrl.teachers.simulated import SimulatedTeacher, SimulatedTeacherConfig

UP = Atom("move", ("up",))
DOWN = Atom("move", ("down",))
DT = 0.04


class FakeTask:
    """A task whose expert always says what the frame says is right (and accepts what the
    frame says is ``also`` right)."""

    name = "fake"
    actions = P.ACTIONS

    def expert(self, frame: dict[str, Any]) -> Atom:
        return frame["right"]

    def acceptable(self, frame: dict[str, Any]) -> frozenset[Atom]:
        return frozenset((frame["right"], *frame.get("also", ())))


def views(
    episode: int, steps: int, robot: Atom, right: Atom = UP, also: tuple[Atom, ...] = ()
) -> list[StepView]:
    """``steps`` views of one episode in which the robot always does ``robot``."""
    out = []
    for k in range(steps):
        out.append(
            StepView(
                episode,
                k,
                k * DT,
                {"right": right, "also": also},
                RState(()),
                RAction(robot) if k else None,
                -1.0,
            )
        )
    return out


def run(teacher: SimulatedTeacher, episodes: range, steps: int, robot: Atom) -> list[FeedbackEvent]:
    events = []
    for e in episodes:
        for v in views(e, steps, robot):
            events.extend(teacher.poll(v))
    return events


def teacher(seed: int = 0, vocabulary: Any = None, **options: Any) -> SimulatedTeacher:
    return SimulatedTeacher(
        FakeTask(),  # type: ignore[arg-type]
        np.random.default_rng(seed),
        SimulatedTeacherConfig(**options),
        vocabulary or load_vocabulary(),
    )


def test_sixty_forty_split_and_twenty_percent_misrecognized() -> None:
    t = teacher(rate=20.0, floor=20.0, min_gap=0.0, when_right=1.0, reaction_time=0.0)
    events = run(t, range(40), 100, DOWN)
    assert len(events) > 2000
    intended = [e.extra["judged"] == "command" for e in events]
    assert np.mean(intended) == pytest.approx(0.6, abs=0.03)
    misheard = np.mean([e.extra["misrecognized"] for e in events])
    assert misheard == pytest.approx(0.2, abs=0.025)
    # A misheard utterance is another vocabulary entry, never something outside it.
    assert all(e.meaning is not None for e in events)
    vocab = load_vocabulary()
    for e in events:
        said = vocab.lookup(e.extra["intended"])
        same = (e.meaning.kind, e.meaning.command, e.meaning.reward, e.meaning.control) == (
            said.kind,
            said.command,
            said.reward,
            said.control,
        )
        assert same != e.extra["misrecognized"]


def test_feedback_fades_with_the_episodes() -> None:
    def count(episode: int, seed: int) -> int:
        t = teacher(seed, rate=5.0, floor=0.0, half_life=10.0, min_gap=0.0, reaction_time=0.0)
        return len(run(t, range(episode, episode + 1), 100, DOWN))

    counts = [count(e, seed) for e in (0, 10, 40) for seed in range(30)]
    first, tenth, fortieth = (np.mean(counts[i : i + 30]) for i in (0, 30, 60))
    # 5/s over 4 s of robot time: ~20 interventions, halved after 10 episodes, 1/16 after 40.
    assert first == pytest.approx(20 * (1 - np.exp(-5 * DT)) / (5 * DT), rel=0.15)
    assert tenth / first == pytest.approx(0.5, abs=0.1)
    assert fortieth / first < 0.12
    assert SimulatedTeacherConfig(rate=2, half_life=5, floor=0.5).rate_at(10**6) == pytest.approx(
        0.5
    )


def test_more_feedback_when_the_robot_errs() -> None:
    quick = {"min_gap": 0.0, "reaction_time": 0.0, "half_life": 1e9}
    wrong = len(run(teacher(seed=1, **quick), range(40), 100, DOWN))
    right = len(run(teacher(seed=1, **quick), range(40), 100, UP))
    assert right / wrong == pytest.approx(0.3, abs=0.08)


def test_commands_are_the_expert_action_and_qualifiers_judge_the_last_one() -> None:
    t = teacher(rate=20.0, floor=20.0, min_gap=0.0, misrecognition=0.0, inconsistency=0.0)
    events = run(t, range(5), 100, DOWN)
    commands = [e for e in events if e.meaning.kind is MeaningKind.COMMAND]
    qualifiers = [e for e in events if e.meaning.kind is MeaningKind.QUALIFIER]
    assert commands and qualifiers
    assert {e.meaning.command for e in commands} == {UP}
    assert {e.meaning.phrase for e in commands} == {"up", "move upwards"}  # both phrases
    assert {e.meaning.reward for e in qualifiers} == {-10.0, -50.0}  # never "goal"
    praise = run(
        teacher(rate=20.0, floor=20.0, min_gap=0.0, misrecognition=0.0, inconsistency=0.0),
        range(5),
        100,
        UP,
    )
    assert {e.meaning.reward for e in praise if e.meaning.kind is MeaningKind.QUALIFIER} == {
        10.0,
        50.0,
    }


def test_an_acceptable_near_tie_is_praised_and_not_countermanded() -> None:
    t = teacher(rate=20.0, floor=20.0, min_gap=0.0, misrecognition=0.0, inconsistency=0.0)
    events = [ev for e in range(5) for v in views(e, 100, DOWN, also=(DOWN,)) for ev in t.poll(v)]
    qualifiers = [e for e in events if e.meaning.kind is MeaningKind.QUALIFIER]
    commands = [e for e in events if e.meaning.kind is MeaningKind.COMMAND]
    assert qualifiers and commands
    assert {e.meaning.reward for e in qualifiers} <= {10.0, 50.0}  # never blamed
    # A command names the robot's own r-action while it is one of the right ones.
    assert {e.meaning.command for e in commands} == {DOWN}


def test_inconsistency_reverses_some_judgements() -> None:
    t = teacher(
        rate=20.0,
        floor=20.0,
        min_gap=0.0,
        misrecognition=0.0,
        inconsistency=0.25,
        command_share=0.0,
        reaction_time=0.0,
    )
    rewards = [e.meaning.reward for e in run(t, range(20), 100, DOWN)]
    assert np.mean([r > 0 for r in rewards]) == pytest.approx(0.25, abs=0.04)


@pytest.mark.parametrize(
    ("levels", "said"),
    [
        ({"good": 10, "goal": 100, "bad": -10}, {10.0, -10.0}),  # two levels: "goal" kept back
        ({"good": 10, "excellent": 50, "bad": -10}, {10.0, 50.0, -10.0}),  # both judge steps
        ({"good": 10, "excellent": 50, "goal": 100, "bad": -10}, {10.0, 50.0, -10.0}),
        ({"goal": 100, "bad": -10, "awful": -100}, {-10.0, -100.0}),  # blame keeps both
    ],
)
def test_the_goals_praise_never_judges_a_step(
    tmp_path: Any, levels: dict[str, int], said: set[float]
) -> None:
    words = "".join(
        f'[[entry]]\nphrase = "{p}"\nkind = "qualifier"\nreward = {r}\n\n'
        for p, r in levels.items()
    )
    (tmp_path / "v.toml").write_text(words)
    t = teacher(
        vocabulary=load_vocabulary(tmp_path / "v.toml"),
        rate=20.0, floor=20.0, min_gap=0.0, misrecognition=0.0, inconsistency=0.3,
        command_share=0.0, strong_share=0.5, reaction_time=0.0,
    )  # fmt: skip
    assert {e.meaning.reward for e in run(t, range(10), 100, DOWN)} == said


def test_feedback_arrives_late_and_is_dated_when_said() -> None:
    t = teacher(rate=5.0, floor=5.0, min_gap=0.0, reaction_time=0.6, reaction_spread=0.3)
    events = run(t, range(40), 100, DOWN)
    delays = np.array([e.time - e.extra["perceived_at"] for e in events])
    assert np.median(delays) == pytest.approx(0.6, rel=0.1)
    assert delays.min() > 0.2
    # Delivered at the first step after it was said, never before.
    for e in events:
        assert e.time >= e.extra["perceived_at"]


def test_words_meant_for_a_finished_episode_are_lost() -> None:
    t = teacher(
        rate=50.0, floor=50.0, when_right=0.0, min_gap=0.0, reaction_time=2.0, reaction_spread=0.0
    )
    # Erring episodes of 10 steps (0.4 s) end before any 2 s reaction is due; each is followed
    # by one of 100 steps (4 s) in which the robot does right, where nothing would be said
    # (when_right 0): words carried over from the short one would be due in it.
    events = []
    for e in range(0, 20, 2):
        for v in views(e, 10, DOWN) + views(e + 1, 100, UP):
            events.extend(t.poll(v))
    assert events == []
    # The teacher does speak in such episodes: the long ones, erring, are spoken about.
    assert run(t, range(20, 22), 100, DOWN)


def test_people_need_time_to_say_something() -> None:
    t = teacher(rate=50.0, floor=50.0, min_gap=0.5)
    events = run(t, range(10), 100, DOWN)
    assert len(events) > 30
    # One thing at a time: the next thought comes only once the last one is said, plus the gap.
    for a, b in itertools.pairwise(events):
        if b.time > a.time:  # same episode
            assert b.extra["perceived_at"] >= a.time + 0.5 - 1e-9


def test_timing_is_the_persons_while_the_robot_runs_slowed_down() -> None:
    # At a quarter of real time, a person's 0.6 s reaction is 0.15 s of robot time, and they
    # speak four times as often per robot second.
    options = {"floor": 2.0, "rate": 2.0, "min_gap": 0.0, "reaction_spread": 0.0}
    real = run(teacher(reaction_time=0.6, **options), range(40), 100, DOWN)
    slow = run(teacher(reaction_time=0.6, time_scale=0.25, **options), range(40), 100, DOWN)
    delays = {round(e.time - e.extra["perceived_at"], 2) for e in slow}
    assert max(delays) <= 0.15 + DT
    assert len(slow) == pytest.approx(4 * len(real), rel=0.25)
    with pytest.raises(UserError):
        SimulatedTeacherConfig(time_scale=0)


def test_same_seed_same_feedback() -> None:
    a = [(e.time, e.text) for e in run(teacher(seed=7), range(10), 100, DOWN)]
    b = [(e.time, e.text) for e in run(teacher(seed=7), range(10), 100, DOWN)]
    c = [(e.time, e.text) for e in run(teacher(seed=8), range(10), 100, DOWN)]
    assert a == b
    assert a != c


def test_answers_when_asked_with_the_expert_action() -> None:
    t = teacher(misrecognition=0.0)
    view = views(0, 1, DOWN)[0]
    assert t.ask(view, [a.atom for a in P.ACTIONS]) == UP
    # Misheard answers that are not commands leave the robot to guess.
    noisy = teacher(misrecognition=1.0)
    answers = [noisy.ask(view, [a.atom for a in P.ACTIONS]) for _ in range(200)]
    assert None in answers and UP not in answers
    assert teacher(answer=0.0).ask(view, [UP]) is None


def test_real_task_expert_is_used() -> None:
    task = get_task("pickplace")
    t = make_teacher("simulated", task, np.random.default_rng(0), {"misrecognition": "0"})
    frame = {
        "gripper": np.array([1.3, 0.7, 0.6]),
        "object": np.array([1.3, 0.7, 0.425]),
        "goal": np.array([1.4, 0.8, 0.5]),
        "fingers": 0.1,
        "time": 0.0,
    }
    view = StepView(0, 0, 0.0, frame, task.predicates.rstate(frame), None, 0.0)
    assert t.ask(view, [a.atom for a in task.actions]) == DOWN


def test_options_are_converted_and_checked() -> None:
    config = SimulatedTeacherConfig.from_options({"misrecognition": "0.4", "speech": "false"})
    assert config.misrecognition == 0.4 and config.speech is False
    with pytest.raises(UserError, match=r"unknown option 'loudness'.*misrecognition"):
        SimulatedTeacherConfig.from_options({"loudness": 1})
    with pytest.raises(UserError, match="misrecognition must be in"):
        SimulatedTeacherConfig(misrecognition=1.5)
    with pytest.raises(UserError, match="must be a number"):
        SimulatedTeacherConfig.from_options({"rate": "often"})
    with pytest.raises(UserError, match="unknown teacher 'nobody'"):
        make_teacher("nobody", get_task("pickplace"), np.random.default_rng(0))


def test_speech_option_goes_through_the_speech_channel(monkeypatch: pytest.MonkeyPatch) -> None:
    heard_as = {"up": "down", "move upwards": None}

    class Result:
        def __init__(self, text: str | None) -> None:
            self.text, self.confidence, self.intensity = text, 0.7, 1.5

    class SpeechChannel:
        def __init__(self, vocabulary: Any) -> None:
            self.said: list[str] = []

        def transmit(self, phrase: str, rng: np.random.Generator) -> Result:
            self.said.append(phrase)
            return Result(heard_as.get(phrase, phrase))

    module = types.ModuleType("teachrl.speech.channel")
    module.SpeechChannel = SpeechChannel  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, "teachrl.speech.channel", module)
    t = teacher(
        rate=20.0, floor=20.0, min_gap=0.0, speech=True, command_share=1.0, inconsistency=0.0
    )
    t.open()
    events = run(t, range(3), 100, DOWN)
    assert events and t._channel.said
    assert {e.text for e in events} == {"down"}  # "move upwards" was not heard at all
    assert all(e.confidence == 0.7 and e.intensity == 1.5 for e in events)


def test_the_rate_fades_smoothly_between_half_lives() -> None:
    """Half a half-life in, the rate is down by a factor sqrt(2), not held until the half-life
    is over; the floor is approached, never crossed."""
    config = SimulatedTeacherConfig(rate=2.0, half_life=10.0, floor=0.0)
    assert config.rate_at(5) == pytest.approx(2.0 * 2**-0.5)
    assert config.rate_at(15) == pytest.approx(2.0 * 2**-1.5)
    floored = SimulatedTeacherConfig(rate=2.0, half_life=10.0, floor=0.5)
    assert floored.rate_at(5) == pytest.approx(0.5 + 1.5 * 2**-0.5)


def test_answers_take_at_most_max_answer_and_no_answer_takes_all_of_it() -> None:
    """A slow answer is cut at ``max_answer``; a question left unanswered keeps the robot
    waiting the whole ``max_answer`` before it guesses."""
    view = views(0, 1, DOWN)[0]
    options = [a.atom for a in P.ACTIONS]
    t = teacher(misrecognition=0.0, answer_time=0.9, answer_spread=1.0, max_answer=1.6)
    latencies = []
    for _ in range(200):
        t.ask(view, options)
        assert t.last_latency is not None
        latencies.append(t.last_latency)
    assert max(latencies) == 1.6 and min(latencies) < 1.6
    silent = teacher(answer=0.0, max_answer=2.5)
    assert silent.ask(view, options) is None and silent.last_latency == 2.5


def test_reaction_times_are_clipped_at_max_reaction() -> None:
    t = teacher(
        rate=20.0, floor=20.0, min_gap=0.0, reaction_time=0.5, reaction_spread=2.0, max_reaction=1.0
    )
    delays = [e.time - e.extra["perceived_at"] for e in run(t, range(20), 100, DOWN)]
    assert delays and max(delays) <= 1.0 + DT + 1e-9


def test_an_answer_that_is_not_one_of_the_options_is_none() -> None:
    """The expert would say "up", but the robot offered only "down": no answer it can take."""
    t = teacher(misrecognition=0.0)
    assert t.ask(views(0, 1, DOWN)[0], [DOWN]) is None and t.last_answer is None
