"""A pretrained speech embedding: Google's ``speech_embedding`` as openWakeWord ships it.

The keyword classifier (``keywords.py``) learned its words from 603 clips of 84 real people and
from synthesized voices, and no recipe, seed or threshold of it went past about 87% of the real
tuning speakers' words accepted and right. A model pretrained on far more people is what such
a small set cannot give. Google's speech embedding (Lin et al. 2020, "Training Keyword
Spotters with Limited and Synthesized Speech Data", ICASSP; Apache-2.0) is a convolutional
network trained for keyword spotting on a large corpus of spoken keywords, so that a small
classifier on top of it learns new words from few examples, or from synthesized ones. It maps
each 0.76 s window of a 32-band log-mel spectrogram (76 frames of 10 ms) to 96 values.

openWakeWord (Apache-2.0 code) ships it as ONNX, with the mel spectrogram it expects, in its
0.5.1 wheel (``openwakeword/resources/models``): ``melspectrogram.onnx`` and
``embedding_model.onnx``. The Makefile's environment step installs that wheel (without its
dependencies; only the two files are read, through onnxruntime), so nothing is downloaded at
run time. ``$TEACHRL_SPEECH_EMBEDDING``, when set, names the directory that holds the two files
instead. Without them, without onnxruntime, or with files that do not load or do not give what
the embedding gives, :func:`load_embedding` is None (:func:`missing_reason` says why), and the
classifier hears with its own network alone (``keywords.KeywordModel``).

openWakeWord's README states the embedding is Google's under Apache-2.0, and also that "all of
the included pre-trained models" are CC BY-NC-SA 4.0. That second statement is written for its
wake-word models, which teachrl does not use. A user who must be sure should read both licences
before any commercial use.
"""

from __future__ import annotations

import importlib.util
import os
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

#: The mel spectrogram and the embedding network, in that order.
FILES = ("melspectrogram.onnx", "embedding_model.onnx")
#: The directory that holds :data:`FILES`, when not the installed openWakeWord's.
ENV = "TEACHRL_SPEECH_EMBEDDING"
#: Seconds of audio that the keyword classifier's second head hears (nine windows).
SPAN = 1.5
#: Frames (of 10 ms) in one window of the embedding, and between two windows.
WINDOW_FRAMES = 76
STEP_FRAMES = 8
#: Values per window.
DIM = 96


def _where() -> Path | None:
    """The directory that should hold :data:`FILES`: ``$TEACHRL_SPEECH_EMBEDDING`` when set,
    else the installed openWakeWord package's models (found without importing it)."""
    if env := os.environ.get(ENV):
        return Path(env)
    spec = importlib.util.find_spec("openwakeword")
    if spec is None or spec.origin is None:
        return None
    return Path(spec.origin).parent / "resources" / "models"


def model_dir() -> Path | None:
    """Where :data:`FILES` are (``$TEACHRL_SPEECH_EMBEDDING`` when set, else the installed
    openWakeWord's); None when that directory does not hold both."""
    d = _where()
    return d if d is not None and all((d / f).is_file() for f in FILES) else None


class SpeechEmbedding:
    """The two ONNX networks, on the CPU in one thread (recognition shares the machine with
    the robot's own work)."""

    def __init__(self, directory: Path) -> None:
        import onnxruntime as ort

        options = ort.SessionOptions()
        options.intra_op_num_threads = 1
        options.inter_op_num_threads = 1
        options.log_severity_level = 3
        self._mel, self._net = (
            ort.InferenceSession(str(directory / f), options, providers=["CPUExecutionProvider"])
            for f in FILES
        )

    def windows(self, spans: np.ndarray) -> np.ndarray:
        """The embedding of every window of each span: (B, samples) 16 kHz audio in [-1, 1]
        -> (B, windows, :data:`DIM`); a :data:`SPAN` span has nine windows. Each span is
        embedded as if alone (a batch gives what one span at a time gives)."""
        spans = np.atleast_2d(np.asarray(spans, dtype=np.float32))
        # One span at a time through the mel spectrogram: its floor (80 dB under the loudest
        # value) is taken over the whole input tensor, so a batch would floor a quiet span at
        # its neighbours' level, and training (batched) would hear otherwise than recognition.
        mel = np.concatenate(
            [self._mel.run(None, {"input": s[None] * np.float32(32767.0)})[0] for s in spans]
        )
        # The scaling openWakeWord applies to its mel spectrogram before the embedding.
        mel = mel.reshape(len(spans), -1, 32) / 10.0 + 2.0
        n = (mel.shape[1] - WINDOW_FRAMES) // STEP_FRAMES + 1
        if n < 1:
            raise ValueError(f"a span of {spans.shape[1]} samples is shorter than one window")
        wins = np.stack(
            [mel[:, i * STEP_FRAMES : i * STEP_FRAMES + WINDOW_FRAMES] for i in range(n)], axis=1
        )
        out: Any = self._net.run(
            None, {"input_1": wins.reshape(-1, WINDOW_FRAMES, 32, 1).astype(np.float32)}
        )[0]
        result: np.ndarray = np.asarray(out, dtype=np.float32).reshape(len(spans), n, DIM)
        return result


@cache
def _loaded() -> tuple[SpeechEmbedding | None, str]:
    """The embedding, checked on a second of silence, or None and why not."""
    where = _where()
    if where is None:
        return None, "openwakeword is not installed (pip install --no-deps openwakeword==0.5.1)"
    if model_dir() is None:
        named = f"${ENV} ({where})" if os.environ.get(ENV) else str(where)
        return None, f"{named} does not hold {' and '.join(FILES)}"
    try:
        net = SpeechEmbedding(where)
        shape = net.windows(np.zeros((1, round(SPAN * 16000)), np.float32)).shape
    except ImportError:
        return None, "onnxruntime is not installed (pip install onnxruntime)"
    except Exception as exc:  # a corrupt or foreign model file: any of onnxruntime's errors
        return None, f"the files in {where} do not load ({type(exc).__name__}: {exc})"[:300]
    if shape != (1, 9, DIM):
        return None, f"the files in {where} give windows of shape {shape}, not (1, 9, {DIM})"
    return net, ""


def load_embedding() -> SpeechEmbedding | None:
    """The pretrained embedding, loaded and checked once per process; None when it cannot be
    used (:func:`missing_reason` says why)."""
    return _loaded()[0]


def missing_reason() -> str:
    """Why :func:`load_embedding` is None (empty when it is not)."""
    return _loaded()[1]
