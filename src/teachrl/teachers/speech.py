"""The speech teacher: a person speaks to the robot through a microphone.

A background thread reads audio (the microphone, or any iterator of PCM chunks for tests), cuts
it into utterances with pocketsphinx's Endpointer, recognizes each one and queues a
:class:`FeedbackEvent`. :meth:`SpeechTeacher.poll` drains the queue without blocking.
"""

from __future__ import annotations

import queue
import threading
from collections.abc import Callable, Iterable

from teachrl.core.vocabulary import Vocabulary
from teachrl.speech.audio import MODEL_RATE
from teachrl.speech.microphone import microphone_chunks, segment_utterances
from teachrl.speech.recognizer import Recognition, Recognizer, RecognizerConfig
from teachrl.teachers.protocol import BaseFeedbackSource, FeedbackEvent, StepView


class SpeechTeacher(BaseFeedbackSource):
    """Spoken feedback: qualifiers become rewards, commands become actions.

    Args:
        vocabulary: the phrases listened for.
        on_heard: called (from the listening thread) with each recognition as it is heard, so a
            UI can show it at once; rejected utterances are reported too (``text`` None).
        config: recognizer settings (confidence threshold, intensity bounds, ...).
        audio_source: PCM chunks (16-bit mono at ``rate``) to listen to instead of the
            microphone; for tests and for replaying recordings.
        rate: the sample rate of ``audio_source``.
    """

    name = "speech"

    def __init__(
        self,
        vocabulary: Vocabulary,
        on_heard: Callable[[Recognition], None] | None = None,
        config: RecognizerConfig | None = None,
        audio_source: Iterable[bytes] | None = None,
        rate: int = MODEL_RATE,
    ) -> None:
        self.vocabulary = vocabulary
        self.on_heard = on_heard
        self.recognizer = Recognizer(vocabulary, config)
        self._source = audio_source
        self._rate = rate
        self._events: queue.Queue[FeedbackEvent] = queue.Queue()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.error: BaseException | None = None

    def open(self) -> None:
        """Start listening in a background thread.

        Raises:
            UserError: no microphone or audio library (raised here, not in the thread).
        """
        if self._thread is not None:
            return
        # microphone_chunks opens it now: a missing one is a one-line error for the caller.
        chunks = self._source if self._source is not None else microphone_chunks(self._rate)
        self._stop.clear()
        self._thread = threading.Thread(target=self._listen, args=(chunks,), daemon=True)
        self._thread.start()

    def _listen(self, chunks: Iterable[bytes]) -> None:
        try:
            for utterance in segment_utterances(self._stoppable(chunks), self._rate):
                result = self.recognizer.recognize_pcm(utterance, self._rate)
                if self.on_heard is not None:
                    self.on_heard(result)
                if result.text is not None:
                    self._events.put(
                        FeedbackEvent(
                            time=0.0,
                            text=result.text,
                            meaning=result.meaning,
                            source=self.name,
                            confidence=result.confidence,
                            intensity=result.intensity,
                            extra={"loudness": result.loudness, "nbest": list(result.nbest)},
                        )
                    )
        except Exception as exc:  # kept for the caller: a thread cannot raise to it
            self.error = exc

    def _stoppable(self, chunks: Iterable[bytes]) -> Iterable[bytes]:
        for chunk in chunks:
            if self._stop.is_set():
                return
            yield chunk

    def wait(self, timeout: float | None = None) -> None:
        """Block until the audio source is exhausted (for finite, injected sources)."""
        if self._thread is not None:
            self._thread.join(timeout)

    def close(self) -> None:
        """Stop listening and release the microphone."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None

    def poll(self, view: StepView) -> list[FeedbackEvent]:
        """Every utterance recognized since the last poll, stamped with the robot's time."""
        events = []
        while True:
            try:
                event = self._events.get_nowait()
            except queue.Empty:
                break
            events.append(
                FeedbackEvent(
                    time=view.time,
                    text=event.text,
                    meaning=event.meaning,
                    source=event.source,
                    confidence=event.confidence,
                    intensity=event.intensity,
                    extra=event.extra,
                )
            )
        return events
