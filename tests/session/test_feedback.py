"""Human feedback in the teaching loop: credit, undo, stop, commands, asking, convergence."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from teachrl.core.demonstrations import tried_episodes
from teachrl.core.relational import Atom, RAction, RState
from teachrl.core.rq import RQConfig, RQLearner
from teachrl.core.shaping import Shaper, ShapingConfig, credit_weights
from teachrl.core.vocabulary import VocabularyError, parse_vocabulary
from teachrl.session.evaluation import EvaluateConfig, evaluate
from teachrl.session.loop import StepReport, TeachingSession
from teachrl.session.training import LearnConfig, learn
from teachrl.storage.vocabulary import load_vocabulary
from teachrl.tasks import get_task, make_env
from teachrl.tasks.pickplace.expert import demonstrate
from teachrl.teachers.protocol import BaseFeedbackSource, FeedbackEvent, StepView

VOCAB = load_vocabulary()
TASK = get_task("pickplace")
UP = Atom("move", ("up",))


class Scripted(BaseFeedbackSource):
    """Says given phrases at given steps, answers asks with ``answer``, remembers what it saw."""

    name = "scripted"

    def __init__(self, script: dict[int, list[str]] | None = None, answer: Atom | None = None):
        self.script = script or {}
        self.answer = answer
        self.views: list[StepView] = []
        self.asked: list[StepView] = []

    def poll(self, view: StepView) -> list[FeedbackEvent]:
        self.views.append(view)
        return [
            FeedbackEvent(view.time, p, VOCAB.lookup(p), self.name)
            for p in self.script.get(view.step, [])
        ]

    def ask(self, view: StepView, options: list[Atom]) -> Atom | None:
        self.asked.append(view)
        return self.answer


def seeded_learner(seed: int = 0, **rq: object) -> RQLearner:
    env = make_env(TASK, "kinematic")
    traces = demonstrate(env, 3, np.random.default_rng(seed))
    env.close()
    learner = RQLearner(RQConfig(**rq))  # type: ignore[arg-type]
    learner.seed_from_demonstrations(tried_episodes(traces, TASK))
    return learner


def session(
    teacher: BaseFeedbackSource | None, learner: RQLearner | None = None
) -> TeachingSession:
    return TeachingSession(
        TASK,
        make_env(TASK, "kinematic"),
        learner or seeded_learner(),
        np.random.default_rng(1),
        teacher,
    )


def run_until(s: TeachingSession, step: int) -> list[StepReport]:
    reports = []
    while not s.done and len(reports) < step:
        reports.append(s.step())
    return reports


def test_a_qualifier_is_credited_to_earlier_steps_by_the_reaction_kernel() -> None:
    s = session(Scripted({30: ["excellent"]}))
    s.begin(seed=5)
    reports = run_until(s, 31)
    assert len(reports) == 31, "the episode ended too early for this test"
    report = reports[30]
    (credit,) = report.credits
    step_times = [r.time for r in reports[:30]]
    expected = credit_weights(report.events[0].time, step_times, s.shaper.config)
    # Every credited step lies 0.2 s to 4 s before the event, weights summing to one.
    assert credit.times == pytest.approx([step_times[i] for i, _ in expected])
    alpha = s.learner.config.alpha
    for (_, _, delta, share), (_, w) in zip(credit.changes, expected, strict=True):
        assert share == pytest.approx(50 * w)
        assert delta == pytest.approx(alpha * 50 * w)
    assert sum(share for *_, share in credit.changes) == pytest.approx(50.0)
    assert report.reward_user == 50.0
    assert s.report().interventions.get("qualifier") == 1


def test_credit_weights_follow_the_gamma_kernel() -> None:
    config = ShapingConfig(min_delay=0.2, max_delay=4.0, peak=0.8, shape=2.0)
    weights = dict(credit_weights(3.0, [-1.5, 0.0, 1.0, 2.2, 2.9], config))
    assert set(weights) == {1, 2, 3}  # 4.5 s and 0.1 s before are outside [0.2, 4]
    # Gamma kernel of shape 2 peaking at 0.8 s: d * exp(-d / 0.8), normalized.
    raw = {i: d * np.exp(-d / 0.8) for i, d in ((1, 3.0), (2, 2.0), (3, 0.8))}
    total = sum(raw.values())
    for i, w in raw.items():
        assert weights[i] == pytest.approx(w / total)
    assert max(weights, key=weights.get) == 3  # the step 0.8 s before weighs most
    # No step in the window: the last step old enough takes it all.
    assert credit_weights(10.0, [0.0, 1.0], config) == [(1, 1.0)]


def test_undo_restores_the_table_exactly() -> None:
    learner = seeded_learner()
    shaper = Shaper(ShapingConfig(), alpha=0.25, model=learner.model)
    states = list(learner.table.states())[:3]
    for i, st in enumerate(states):
        for a in learner.table.actions(st)[:1]:
            shaper.record_step(0.1 * i, st, a)
    before = {(st, a): learner.table.q(st, a) for st in states for a in learner.table.actions(st)}
    model_before = copy.deepcopy(learner.model)
    shaper.apply(learner.table, 0.5, -50.0)
    shaper.apply(learner.table, 0.9, 10.0, intensity=2.0)
    assert any(learner.table.q(*k) != v for k, v in before.items())
    assert shaper.undo(learner.table) is not None
    assert shaper.undo(learner.table) is not None
    assert shaper.undo(learner.table) is None  # nothing left to undo
    for k, v in before.items():
        assert learner.table.q(*k) == pytest.approx(v, abs=1e-12)
    # The model's user rewards (used by planning) are taken back too.
    for st in states:
        for a in learner.table.actions(st):
            after = learner.model._cells.get(st, {}).get(a)
            was = model_before._cells.get(st, {}).get(a)
            assert (after.user_reward if after else 0.0) == pytest.approx(
                was.user_reward if was else 0.0, abs=1e-12
            )


def test_undo_in_the_loop_cancels_the_qualifier_before_it() -> None:
    def table_after(script: dict[int, list[str]]) -> dict[tuple[RState, RAction], float]:
        s = session(Scripted(script), seeded_learner())
        s.begin(seed=3)
        run_until(s, 25)
        t = s.learner.table
        return {(st, a): t.q(st, a) for st in t.states() for a in t.actions(st)}

    plain = table_after({})
    undone = table_after({20: ["terrible", "undo"]})
    assert undone.keys() == plain.keys()
    for k, v in plain.items():
        assert undone[k] == pytest.approx(v, abs=1e-9)
    kept = table_after({20: ["terrible"]})
    assert any(abs(kept[k] - v) > 1e-6 for k, v in plain.items())


def test_stop_ends_the_episode_at_once() -> None:
    s = session(Scripted({4: ["stop"]}))
    s.begin(seed=2)
    reports = run_until(s, 50)
    assert len(reports) == 5
    last = reports[-1]
    assert last.how == "stopped" and last.done and last.raction is None
    assert s.done and s.report().stopped and s.report().steps == 4
    assert s.report().interventions.get("control") == 1
    with pytest.raises(RuntimeError):
        s.step()


def test_a_command_is_executed_now_and_counted_as_shown() -> None:
    s = session(Scripted({3: ["move upwards"]}))
    s.begin(seed=4)
    reports = run_until(s, 4)
    r = reports[3]
    assert r.how == "commanded" and r.raction is not None and r.raction.atom == UP
    assert r.command is not None and r.command[2] > 0  # the gripper went up
    assert r.raction.preconditions == TASK.preconditions(UP, r.rstate)
    entry = s.learner.table.entry(r.rstate, r.raction)
    assert entry is not None and entry.shown >= 1
    assert s.report().interventions.get("command") == 1


def test_a_command_that_cannot_apply_is_refused() -> None:
    # At the start the hand is open and empty: "release" (re-open a closed, empty hand) cannot
    # apply, and a misheard "open the hand" must not make the robot drop what it may carry.
    s = session(Scripted({1: ["open the hand"]}))
    s.begin(seed=4)
    reports = run_until(s, 2)
    assert not TASK.applicable(Atom("release"), reports[1].rstate)
    assert reports[1].how != "commanded"
    assert [e.text for e in reports[1].refused] == ["open the hand"]
    counts = s.report().interventions
    assert counts["command"] == 1 and counts["refused"] == 1


def test_asking_offers_only_the_applicable_actions() -> None:
    offered: list[list[Atom]] = []

    class Recording(Scripted):
        def ask(self, view: StepView, options: list[Atom]) -> Atom | None:
            offered.append(options)
            return None

    s = session(Recording(), RQLearner(RQConfig()))
    s.begin(seed=6)
    first = s.step()
    assert offered and set(offered[0]) == {
        a.atom for a in TASK.actions if TASK.applicable(a.atom, first.rstate)
    }
    assert Atom("grasp") not in offered[0]


def test_asking_builds_a_new_raction_from_the_answer() -> None:
    teacher = Scripted(answer=Atom("grasp"))
    s = session(teacher, RQLearner(RQConfig()))  # knows nothing: asks in every new r-state
    s.begin(seed=6)
    first = s.step()
    assert first.how == "asked" and teacher.asked
    assert first.raction == RAction(Atom("grasp"), TASK.preconditions(Atom("grasp"), first.rstate))
    assert s.learner.table.actions(first.rstate) == [first.raction]
    assert s.learner.table.entry(first.rstate, first.raction).shown == 1
    assert s.report().interventions["asked"] >= 1


def test_only_the_step_that_asked_is_marked_as_deciding() -> None:
    teacher = Scripted(answer=UP)
    s = session(teacher, RQLearner(RQConfig()))  # knows nothing: asks in every new r-state
    s.begin(seed=6)
    reports = run_until(s, 40)
    asked = [r for r in reports if r.how == "asked"]
    assert len(teacher.asked) >= 2 and len(asked) > len(teacher.asked)  # r-steps go on
    assert sum(r.decided for r in asked) == len(teacher.asked)


def test_feedback_given_while_the_robot_waits_judges_the_steps_before_the_question() -> None:
    class Holding(Scripted):
        """Like a person at the keys: "good" typed while the robot waits is held for a poll."""

        holds_while_asking = True

        def __init__(self) -> None:
            super().__init__(answer=UP)
            self.held: list[FeedbackEvent] = []

        def poll(self, view: StepView) -> list[FeedbackEvent]:
            held, self.held = self.held, []
            return held + super().poll(view)

        def ask(self, view: StepView, options: list[Atom]) -> Atom | None:
            if view.step > 0:
                self.held.append(FeedbackEvent(view.time, "good", VOCAB.lookup("good"), "keys"))
            return super().ask(view, options)

    teacher = Holding()
    s = session(teacher, RQLearner(RQConfig()))  # knows nothing: asks in every new r-state
    reports: list[StepReport] = []
    s.on_step = reports.append
    s.begin(seed=6)
    while len(teacher.asked) < 3 and not s.done:
        s.step()
    taken = [i for i, r in enumerate(reports) if r.how == "feedback"]
    assert taken, "the held 'good' was taken during the step that asked"
    first = reports[taken[0]]
    assert first.credits and first.credits[0].changes  # the steps before the question
    assert reports[taken[0] + 1].how == "asked"  # before the answer's own step


def test_a_command_that_is_no_answer_is_recorded_as_refused() -> None:
    """While the robot waits for an answer, a command it cannot take there ("grab" for a move)
    is no answer: the step that asked reports it as refused, so the record keeps it."""

    class Keys(Scripted):
        def __init__(self) -> None:
            super().__init__(answer=UP)
            self.not_answers: list[FeedbackEvent] = []

        def ask(self, view: StepView, options: list[Atom]) -> Atom | None:
            grab = VOCAB.lookup("grab")
            assert grab is not None and grab.command not in options
            self.not_answers.append(FeedbackEvent(view.time, "grab", grab, "keys"))
            return super().ask(view, options)

        def take_not_answers(self) -> list[FeedbackEvent]:
            taken, self.not_answers = self.not_answers, []
            return taken

    teacher = Keys()
    s = session(teacher, RQLearner(RQConfig()))  # knows nothing: asks in every new r-state
    s.begin(seed=6)
    reports = []
    while not teacher.asked and not s.done:
        reports.append(s.step())
    asked = reports[-1]
    assert asked.how == "asked"
    assert [e.text for e in asked.refused] == ["grab"] and asked.refused[0] in asked.events
    assert s.report().interventions["refused"] == 1


def test_what_a_stopped_session_still_holds_goes_into_the_record() -> None:
    """Ctrl-C while the robot waits for an answer: the keys still hold what the person typed.
    ``settle`` credits the qualifier and reports the command, which nothing will carry out, as
    refused, so the session record keeps both (they were shown on screen, and lost)."""

    class Holding(Scripted):
        def __init__(self) -> None:
            super().__init__()
            self.held: list[FeedbackEvent] = []

        def poll(self, view: StepView) -> list[FeedbackEvent]:
            held, self.held = self.held, []
            return held + super().poll(view)

    teacher = Holding()
    s = session(teacher)
    reports: list[StepReport] = []
    s.on_step = reports.append
    s.begin(seed=6)
    run_until(s, 5)
    said = [FeedbackEvent(s.time, p, VOCAB.lookup(p), "keys") for p in ("bad", "up")]
    teacher.held.extend(said)
    before = len(reports)
    s.settle()
    settled = reports[before:]
    assert [r.how for r in settled] == ["feedback", "feedback"]
    assert [e.text for r in settled for e in r.events] == ["bad", "up"]
    assert settled[0].credits and settled[0].reward_user < 0  # the qualifier, credited
    assert [e.text for e in settled[1].refused] == ["up"] and not s.has_pending
    s.settle()  # nothing more held: nothing more reported
    assert len(reports) == before + 2


def test_a_qualifier_before_the_first_step_adds_no_reward() -> None:
    s = session(Scripted({0: ["excellent"]}))
    s.begin(seed=8)
    first = s.step()
    assert first.events and first.credits and not first.credits[0].changes
    assert first.reward_user == 0.0
    run_until(s, 500)
    report = s.report()
    assert report.reward == pytest.approx(report.task_reward)


def test_the_teacher_sees_the_raction_it_judges() -> None:
    teacher = Scripted()
    s = session(teacher)
    s.begin(seed=8)
    reports = run_until(s, 10)
    assert teacher.views[0].raction is None
    for view, before in zip(teacher.views[1:], reports, strict=False):
        assert view.raction == before.raction and view.reward == before.reward_task


def test_unknown_words_are_counted_not_fatal() -> None:
    s = session(Scripted())
    s.begin(seed=9)
    s.give(FeedbackEvent(0.0, "blorp", None, "web"))
    s.step()
    assert s.report().interventions.get("unknown") == 1


def test_vocabulary_errors_name_the_entry() -> None:
    text = """
[[entry]]
phrase = "good"
kind = "qualifier"
reward = 10

[[entry]]
phrase = "jump"
kind = "command"
"""
    with pytest.raises(VocabularyError, match=r"entry 2 \('jump'\).*needs 'command'"):
        parse_vocabulary(text)
    with pytest.raises(VocabularyError, match=r"entry 1 \('meh'\).*numeric 'reward'"):
        parse_vocabulary('[[entry]]\nphrase = "meh"\nkind = "qualifier"\nreward = "lots"\n')


@pytest.mark.slow
def test_learning_converges_with_misheard_and_late_feedback() -> None:
    """20% misrecognized, delayed, fading feedback: the final policy still solves new tasks."""
    reports: list[StepReport] = []
    result = learn(
        LearnConfig(
            condition="hd-rl-fb",
            episodes=150,
            seed=3,
            teacher_options={"misrecognition": 0.2, "reaction_time": 0.6},
        ),
        on_step=reports.append,
    )
    interventions = sum(sum(r.interventions.values()) for r in result.episodes)
    # The teacher did intervene (78 times: commands taken as its preference leave it less to
    # correct than the paper's loop did, which had over 100), and about a fifth was misheard.
    assert interventions > 50
    said = [e for r in reports for e in r.events if "misrecognized" in e.extra]
    misheard = np.mean([e.extra["misrecognized"] for e in said])
    assert len(said) > 50 and 0.1 <= misheard <= 0.3
    tail = [r.success for r in result.episodes[-30:]]
    assert np.mean(tail) >= 0.85
    scores = evaluate(result.learner.table, result.task, EvaluateConfig(seed=10_003))
    assert scores.success >= 0.9


def test_the_teachers_times_are_a_persons_seconds_on_the_robot_clock() -> None:
    """At any robot speed the teacher reacts in a person's seconds (at most 3 s of robot time),
    and the same motion costs four times the robot time at a quarter of the speed."""
    delays: dict[float, list[float]] = {}
    for speed in (0.25, 1.0):
        reports: list[StepReport] = []
        learn(
            LearnConfig(condition="hd-rl-fb", episodes=6, seed=2, teaching_speed=speed),
            on_step=reports.append,
        )
        delays[speed] = [e.time - e.extra["perceived_at"] for r in reports for e in r.events]
        assert delays[speed] and max(delays[speed]) <= 3.0 + 1.0  # + one step of the clock
    assert np.median(delays[1.0]) == pytest.approx(np.median(delays[0.25]), rel=0.5)
    with pytest.raises(ValueError, match="teaching_speed"):
        LearnConfig(teaching_speed=0)


def test_a_stop_that_ends_a_question_stops_the_robot_where_it_stands() -> None:
    """The stop was held for the next step, and the robot first took a random primitive:
    it moved after the person said "stop"."""
    from teachrl.teachers.keyboard import KeyboardTeacher

    keys = KeyboardTeacher(VOCAB, ask_timeout=5.0)
    env = make_env(TASK, "kinematic", max_episode_steps=30)
    session = TeachingSession(TASK, env, RQLearner(), np.random.default_rng(0), keys)
    session.begin(seed=3)
    before = {k: np.array(v) for k, v in session.frame.items()}
    import threading

    # Said while the robot asks in its first r-state, which it never saw.
    threading.Timer(0.3, keys.type, ["x"]).start()
    report = session.step()
    assert report.how == "stopped" and report.done and report.command is None
    assert session.report().steps == 0 and session.report().stopped
    assert session.report().interventions.get("asked") == 1
    assert [e.meaning.control for e in report.events if e.meaning] == ["stop"]
    after = session.frame
    assert all(np.array_equal(before[k], np.asarray(after[k])) for k in before)  # unmoved
