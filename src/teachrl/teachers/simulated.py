"""A simulated teacher for experiments, modelled on what the paper observed of its user (section 4).

It watches the robot as a person would and speaks through the teaching vocabulary:

- it intervenes *sporadically*, a few times a second of robot time at first and less as learning
  goes on (the rate halves every ``half_life`` episodes, down to a floor), and more readily when
  the robot does something wrong;
- about 60% of its interventions are *commands* (the expert's r-action, or the robot's own when
  that is one of the right ones, said with one of the vocabulary's phrases for it) and 40%
  *qualifiers* judging the robot's last r-action against what the task calls right there
  (``Task.acceptable``: the expert's r-action, and on a task with near ties the others a person
  would accept; "good"/"excellent" for one of them, "bad"/"terrible" otherwise);
- it reacts *late*: what it says was decided on what it saw a reaction time earlier (robot
  seconds, log-normally distributed), and the event carries the time it was said;
- about 20% of its utterances are *misrecognized* (replaced by another vocabulary entry, as a
  speech recognizer would), or go through the real speech channel with ``speech=True``;
- it is sometimes *inconsistent*: it commands a wrong action or judges the wrong way round.

It answers :meth:`SimulatedTeacher.ask` with the expert's action, after a human decision time
(:attr:`SimulatedTeacherConfig.answer_time`) that the robot spends standing still: the loop
counts it as robot time. All randomness comes from the generator it is given, so a run is
reproducible from its seed.

Where its timing comes from: the reaction time (median 0.5 s, at most 3 s) is within the
0.2-0.8 s delays of human reward that TAMER's credit assignment assumes (Knox & Stone, 2009,
"Interactively shaping agents via human reinforcement", K-CAP); the time to answer a question
grows with the number of choices by the Hick-Hyman law (Hick, 1952; Hyman, 1953: about 0.15-0.2 s
per bit of choice), on top of seeing the situation, starting to speak and saying a short phrase
(0.9 s: naming a seen object takes about 0.6 s to the onset of speech, Indefrey & Levelt, 2004,
"The spatial and temporal signatures of word production components", Cognition 92, and a
one- or two-word phrase about 0.3 s more), which puts a decision among 6-8 r-actions near 1.5 s
and the slow tail near 3 s. Both times are log-normal, as human response times are skewed to
the right; their spreads (sigma 0.4 and 0.3 of the logarithm) are this project's choice, not a
published figure.
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from dataclasses import dataclass
from typing import Any

import numpy as np

from teachrl.core.relational import Atom
from teachrl.core.vocabulary import Meaning, MeaningKind, Vocabulary
from teachrl.errors import TaskLacks, UserError
from teachrl.tasks.base import Task
from teachrl.teachers.protocol import BaseFeedbackSource, FeedbackEvent, StepView


@dataclass(frozen=True)
class SimulatedTeacherConfig:
    """How the simulated teacher behaves; every field is a ``--teacher-option``."""

    rate: float = 2.0
    """Interventions per second in the first episode, while the robot errs."""
    when_right: float = 0.3
    """Relative rate while the robot does the right thing (people speak up about mistakes)."""
    half_life: float = 15.0
    """Episodes after which the rate has halved: feedback fades as learning goes on."""
    floor: float = 0.1
    """Interventions per second the rate never falls below (occasional suggestions)."""
    command_share: float = 0.6
    """Share of interventions that are commands; the rest are qualifiers (the paper: 60/40)."""
    strong_share: float = 0.3
    """Share of qualifiers said strongly ("excellent", "terrible") rather than mildly."""
    misrecognition: float = 0.2
    """Probability that an utterance is heard as another vocabulary entry (the paper: ~20%)."""
    inconsistency: float = 0.05
    """Probability that the teacher itself is wrong: a wrong command, a judgement reversed."""
    reaction_time: float = 0.5
    """Median reaction time (s) between seeing something and saying it."""
    reaction_spread: float = 0.4
    """Spread of the reaction time (sigma of its logarithm)."""
    max_reaction: float = 3.0
    """Longest reaction time (s); the distribution is clipped here."""
    min_gap: float = 0.4
    """Seconds after saying something before the teacher can notice the next thing: one
    utterance at a time, and saying it takes time."""
    answer: float = 1.0
    """Probability of answering when the robot asks what to do in an unseen r-state."""
    answer_time: float = 0.9
    """Seconds to answer a question with one choice: seeing the situation, starting to speak
    and saying the phrase. The robot stands still meanwhile."""
    answer_per_bit: float = 0.2
    """Seconds more per bit of choice (Hick-Hyman): the median answer takes ``answer_time +
    answer_per_bit * log2(options + 1)``."""
    answer_spread: float = 0.3
    """Spread of the answer time (sigma of its logarithm)."""
    max_answer: float = 5.0
    """Longest answer (s); also how long the robot waits before guessing when no answer comes."""
    time_scale: float = 1.0
    """Robot-clock seconds per second of the person's: the rates, reaction times and gap above
    are the person's seconds. 1 wherever the loop's clock is the robot's at the speed the
    person watches it (:attr:`~teachrl.session.loop.LoopConfig.speed`), as in
    :func:`~teachrl.session.training.learn` and every benchmark; kept for a loop whose clock is
    not the person's."""
    speech: bool = False
    """Speak through :class:`teachrl.speech.channel.SpeechChannel` (espeak-ng and the
    recognizer) instead of the misrecognition model above."""

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            number = isinstance(value, int | float) and not isinstance(value, bool)
            if number and not math.isfinite(value):
                raise UserError(f"teacher option {f.name} must be a finite number, not {value}")
        for name in (
            "when_right",
            "command_share",
            "strong_share",
            "misrecognition",
            "inconsistency",
            "answer",
        ):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise UserError(f"teacher option {name} must be in [0, 1], not {value}")
        for name in (
            "rate",
            "floor",
            "min_gap",
            "reaction_spread",
            "answer_per_bit",
            "answer_spread",
        ):
            if getattr(self, name) < 0:
                raise UserError(f"teacher option {name} must be >= 0")
        if self.time_scale <= 0:
            raise UserError("teacher option time_scale must be > 0")
        if self.floor > self.rate:
            raise UserError("teacher option floor must not exceed rate")
        if self.half_life <= 0:
            raise UserError("teacher option half_life must be > 0")
        if not 0 <= self.reaction_time <= self.max_reaction:
            raise UserError("teacher options need 0 <= reaction_time <= max_reaction")
        if not 0 <= self.answer_time <= self.max_answer:
            raise UserError("teacher options need 0 <= answer_time <= max_answer")

    def answer_median(self, options: int) -> float:
        """The median seconds to choose among ``options`` r-actions and say it.

        >>> round(SimulatedTeacherConfig().answer_median(7), 2)
        1.5
        """
        return self.answer_time + self.answer_per_bit * math.log2(max(options, 0) + 1)

    def rate_at(self, episode: int) -> float:
        """Interventions per second (while the robot errs) in episode ``episode`` (from 0).

        >>> SimulatedTeacherConfig(rate=2.0, half_life=10, floor=0.0).rate_at(10)
        1.0
        """
        fade = 0.5 ** (max(episode, 0) / self.half_life)
        return float(self.floor + (self.rate - self.floor) * fade)

    @classmethod
    def from_options(cls, options: dict[str, Any]) -> SimulatedTeacherConfig:
        """A config from ``--teacher-option key=value`` pairs; strings are converted to the
        field's type, and an unknown key is a :class:`UserError` naming the valid ones."""
        fields = {f.name: f for f in dataclasses.fields(cls)}
        values: dict[str, Any] = {}
        for key, raw in options.items():
            name = key.replace("-", "_")
            if name not in fields:
                raise UserError(
                    f"unknown option {key!r} for the simulated teacher; "
                    f"choose from {', '.join(fields)}, vocabulary"
                )
            values[name] = _convert(name, raw, fields[name].type)
        return cls(**values)


def resolved_options(options: dict[str, Any]) -> dict[str, Any]:
    """The simulated teacher's ``--teacher-option`` pairs with every option resolved: keys as
    the config spells them, values converted, defaults filled in (the vocabulary file kept as
    given). Two runs whose teachers behave alike get the same dict, so ``max-answer=4`` and
    ``max_answer=4``, or a default given explicitly, are one setting when a run resumes.

    Raises:
        UserError: an unknown option or a bad value.
    """
    options = dict(options)
    vocabulary = options.pop("vocabulary", None)
    resolved = dataclasses.asdict(SimulatedTeacherConfig.from_options(options))
    if vocabulary is not None:
        resolved["vocabulary"] = vocabulary
    return resolved


def _convert(name: str, raw: Any, annotation: Any) -> Any:
    kind = str(annotation)
    if "bool" in kind:
        if isinstance(raw, bool):
            return raw
        text = str(raw).strip().lower()
        if text in ("1", "true", "yes", "on"):
            return True
        if text in ("0", "false", "no", "off"):
            return False
        raise UserError(f"teacher option {name} must be true or false, not {raw!r}")
    try:
        return float(raw)
    except (TypeError, ValueError):
        raise UserError(f"teacher option {name} must be a number, not {raw!r}") from None


@dataclass
class _Utterance:
    due: float
    intended: Meaning
    perceived_at: float
    judged: str


class SimulatedTeacher(BaseFeedbackSource):
    """An expert watching the robot, speaking late, sometimes misheard, less and less often."""

    name = "simulated"

    def __init__(
        self,
        task: Task,
        rng: np.random.Generator,
        config: SimulatedTeacherConfig | None = None,
        vocabulary: Vocabulary | None = None,
    ) -> None:
        if vocabulary is None:
            from teachrl.storage.vocabulary import load_vocabulary

            vocabulary = load_vocabulary(task=task)
        self.task = task
        self.rng = rng
        self.config = config or SimulatedTeacherConfig()
        self.vocabulary = vocabulary
        self._atoms = tuple(dict.fromkeys(a.atom for a in task.actions))
        self._phrases = list(vocabulary)
        self._praise, self._blame = _qualifier_levels(vocabulary)
        self._channel: Any = None
        self._episode = -1
        self._previous: StepView | None = None
        self._queue: deque[_Utterance] = deque()
        self._busy_until = -math.inf
        self._last_result: Any = None
        self.last_latency: float | None = None
        """Seconds the last answer to :meth:`ask` took (the robot's wait; read by the loop)."""
        self.last_answer: FeedbackEvent | None = None
        """The answer to the last question, as heard (None: none came, or none was an option),
        for the session record."""
        self.spoken = 0
        """Utterances so far (for statistics)."""

    # -- device ---------------------------------------------------------------------------
    def open(self) -> None:
        """Build the speech channel when ``speech`` is on (a missing extra is a UserError)."""
        if self.config.speech and self._channel is None:
            from teachrl.speech.channel import SpeechChannel

            self._channel = SpeechChannel(self.vocabulary)

    # -- the protocol ---------------------------------------------------------------------
    def poll(self, view: StepView) -> list[FeedbackEvent]:
        """What the teacher says by ``view.time``: utterances decided earlier, now due."""
        if view.episode != self._episode:
            if self._episode < 0:
                # A task without an expert fails here, before anything is learned, not at
                # the first mistake this teacher would have spoken about.
                self._expert(view.frame)
            # Words meant for the last episode are lost: the robot has moved on.
            self._episode = view.episode
            self._queue.clear()
            self._previous = None
            self._busy_until = -math.inf
        previous, self._previous = self._previous, view
        if previous is not None and view.raction is not None:
            self._watch(previous, view)
        events = []
        while self._queue and self._queue[0].due <= view.time + 1e-9:
            event = self._say(self._queue.popleft())
            if event is not None:
                events.append(event)
        return events

    def ask(self, view: StepView, options: list[Atom]) -> Atom | None:
        """The expert's action after a human decision time (:attr:`last_latency`, which the
        robot spends waiting), though it may be misheard."""
        c = self.config
        self.last_answer = None
        if self.rng.random() >= c.answer:
            self.last_latency = c.max_answer  # the robot waits in vain, then guesses
            return None
        median = c.answer_median(len(options))
        spread = math.exp(c.answer_spread * float(self.rng.standard_normal()))
        self.last_latency = min(median * spread, c.max_answer)
        meaning = self._command_phrase(self._expert(view.frame))
        if meaning is None:
            return None
        heard, confidence, intensity = self._transmit(meaning)
        if heard is None or heard.kind is not MeaningKind.COMMAND or heard.command not in options:
            return None
        extra = {"intended": meaning.phrase, "misrecognized": _sense(heard) != _sense(meaning)}
        self.last_answer = FeedbackEvent(
            view.time + self.last_latency, heard.phrase, heard, self.name, confidence, intensity,
            extra,
        )  # fmt: skip
        return heard.command

    def _expert(self, frame: Any) -> Atom:
        """The task's expert r-action for ``frame``, checked: a user's expert that names no
        r-action of the task would have the teacher blame every step, silently."""
        atom = self.task.expert(frame)
        if atom not in self._atoms:
            raise TaskLacks(
                f"task {self.task.name}: expert returned {atom!r}, which is none of its "
                f"r-actions ({', '.join(str(a) for a in self._atoms)}); return one of their "
                "Atoms, e.g. task.actions[0].atom"
            )
        return atom

    # -- watching and deciding -------------------------------------------------------------
    def _watch(self, before: StepView, now: StepView) -> None:
        """Perhaps decide to say something about the step from ``before`` to ``now``."""
        c = self.config
        assert now.raction is not None
        # Judged against every r-action a person would call right there, not only the one
        # the expert would pick: a near tie is not a mistake worth a "bad".
        correct = now.raction.atom in self.task.acceptable(before.frame)
        dt = max(now.time - before.time, 0.0) / c.time_scale  # the person's seconds
        rate = c.rate_at(now.episode) * (1.0 if not correct else c.when_right)
        if self.rng.random() >= 1.0 - math.exp(-rate * dt):
            return
        if now.time < self._busy_until:
            return  # still thinking of or saying the last thing: this one goes unsaid
        due = now.time + self._reaction_time() * c.time_scale
        wrong = self.rng.random() < c.inconsistency
        if self.rng.random() < c.command_share:
            # Commands say what to do in the state just seen, which may be stale on arrival; a
            # person who calls the robot's r-action right there does not order another one.
            atom = now.raction.atom
            if atom not in self.task.acceptable(now.frame):
                atom = self._expert(now.frame)
            if wrong:
                others = [a.atom for a in self.task.actions if a.atom != atom]
                atom = others[int(self.rng.integers(len(others)))] if others else atom
            meaning = self._command_phrase(atom)
            judged = "command"
        else:
            good = correct != wrong
            strong = self.rng.random() < c.strong_share
            levels = self._praise if good else self._blame
            meaning = self._pick(levels[1] if strong and levels[1] else levels[0])
            judged = "right" if correct else "wrong"
        if meaning is None:
            return
        self._busy_until = due + c.min_gap * c.time_scale
        self._queue.append(_Utterance(due, meaning, now.time, judged))

    def _reaction_time(self) -> float:
        c = self.config
        if c.reaction_time <= 0:
            return 0.0
        t = c.reaction_time * math.exp(c.reaction_spread * float(self.rng.standard_normal()))
        return min(t, c.max_reaction)

    def _say(self, utterance: _Utterance) -> FeedbackEvent | None:
        self.spoken += 1
        heard, confidence, intensity = self._transmit(utterance.intended)
        extra = {
            "intended": utterance.intended.phrase,
            "perceived_at": utterance.perceived_at,
            "judged": utterance.judged,
            "misrecognized": heard is None or _sense(heard) != _sense(utterance.intended),
        }
        if heard is None:
            if not self.config.speech:
                return None
            text = getattr(self._last_result, "text", None)
            if text is None:
                return None  # nothing heard at all
            return FeedbackEvent(utterance.due, text, None, self.name, confidence, intensity, extra)
        return FeedbackEvent(
            utterance.due, heard.phrase, heard, self.name, confidence, intensity, extra
        )

    def _transmit(self, meaning: Meaning) -> tuple[Meaning | None, float, float]:
        """What the robot hears of ``meaning``: (meaning or None, confidence, intensity)."""
        self._last_result = None
        if self.config.speech:
            if self._channel is None:
                self.open()
            result = self._channel.transmit(meaning.phrase, self.rng)
            self._last_result = result
            text = getattr(result, "text", None)
            heard = self.vocabulary.lookup(text) if text else None
            return heard, float(result.confidence), float(result.intensity)
        if self.rng.random() < self.config.misrecognition:
            # Heard as an entry that means something else (a synonym would be no error).
            others = [m for m in self._phrases if _sense(m) != _sense(meaning)]
            if others:
                return others[int(self.rng.integers(len(others)))], 1.0, 1.0
        return meaning, 1.0, 1.0

    def _command_phrase(self, atom: Atom) -> Meaning | None:
        return self._pick(self.vocabulary.commands_for(atom))

    def _pick(self, meanings: list[Meaning]) -> Meaning | None:
        if not meanings:
            return None
        return meanings[int(self.rng.integers(len(meanings)))]


def _sense(m: Meaning) -> tuple[Any, ...]:
    """What a phrase does, whatever its words."""
    return (m.kind, m.reward, m.command, m.control)


GOAL_REWARD = 100.0
"""A qualifier's reward this large is the paper's "goal" (Table 1: +100), said of reaching it."""


def _qualifier_levels(
    vocabulary: Vocabulary,
) -> tuple[tuple[list[Meaning], list[Meaning]], tuple[list[Meaning], list[Meaning]]]:
    """(mild, strong) praise and (mild, strong) blame phrases from the vocabulary's rewards.

    Mild praise is the smallest positive reward ("good" +10), strong the next ("excellent" +50);
    a goal's reward (:data:`GOAL_REWARD` or more: "goal" +100) is kept for reaching the goal
    and never used to judge a step, whatever the other levels (with "good" +10 and "goal" +100
    only, steps are praised "good" alone). Blame is the mirror image, with no level kept back:
    the least blame is mild ("bad" -10), the next strong ("terrible" -50).
    """
    quals = vocabulary.of_kind(MeaningKind.QUALIFIER)
    pos = sorted({m.reward for m in quals if 0 < m.reward < GOAL_REWARD})
    neg = sorted({m.reward for m in quals if m.reward < 0}, reverse=True)

    def level(rewards: list[float], i: int) -> list[Meaning]:
        return [m for m in quals if m.reward == rewards[i]] if i < len(rewards) else []

    return (level(pos, 0), level(pos, 1)), (level(neg, 0), level(neg, 1))


def make_simulated_teacher(
    task: Task, rng: np.random.Generator, options: dict[str, Any]
) -> SimulatedTeacher:
    """The registry's factory: ``options`` are ``--teacher-option`` pairs (plus ``vocabulary``)."""
    from teachrl.storage.vocabulary import load_vocabulary

    options = dict(options)
    path = options.pop("vocabulary", None)
    if path is not None and not str(path).strip():  # "vocabulary=": read as the directory "."
        raise UserError("--teacher-option vocabulary= names no file; give vocabulary=FILE.toml")
    vocabulary = load_vocabulary(path, task)
    return SimulatedTeacher(task, rng, SimulatedTeacherConfig.from_options(options), vocabulary)
