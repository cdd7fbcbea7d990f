"""The live view's pictures: rendered and encoded in a thread of their own, once for every tab.

The teaching loop never renders: it hands :class:`FrameRenderer` cheap copies of the robot's
state (a task's :class:`~teachrl.tasks.base.LiveView` captures them, for Fetch several per control
step) with the wall time each should be seen at, and goes on with the robot and its feedback.
The renderer's thread picks the newest state that is due, renders it with the view, encodes it
as JPEG once and hands the bytes to the hub, which sends the same bytes to every tab. It renders
at most ``fps`` pictures a second and skips states it has no time for, so a slow renderer shows
fewer pictures but never holds the robot back. MuJoCo's renderer and Pillow's encoder release
the GIL while they work, so the loop's thread runs meanwhile.
"""

from __future__ import annotations

import io
import threading
import time as wallclock
from collections import deque
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from teachrl.tasks.base import LiveView

QUEUE = 2000
"""Most states waiting to be shown (the oldest go first beyond it)."""
JPEG_QUALITY = 80
"""JPEG quality of the pictures (a 320x240 Fetch picture is about 9 KB)."""


def encode_jpeg(image: np.ndarray, quality: int = JPEG_QUALITY) -> bytes:
    """An RGB picture as JPEG bytes (what the live view shows)."""
    from PIL import Image

    buffer = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(image, dtype=np.uint8)).save(
        buffer, format="JPEG", quality=quality
    )
    return buffer.getvalue()


class FrameRenderer:
    """Renders a live view's captured states in its own thread and publishes them as JPEG.

    Args:
        view: the task's live view (its :meth:`~teachrl.tasks.base.LiveView.render` and
            ``close`` run in this renderer's thread only).
        fps: most pictures per second.
        publish: called with each picture's JPEG bytes (the hub's ``frame``).
        on_error: called once with a message if rendering fails (rendering then stops).
    """

    def __init__(
        self,
        view: LiveView,
        fps: float,
        publish: Callable[[bytes], None] | None = None,
        on_error: Callable[[str], None] | None = None,
    ) -> None:
        self.view = view
        self.period = 1.0 / fps
        self.publish = publish
        self.on_error = on_error
        self.rendered = 0
        """Pictures rendered and published so far."""
        self.render_seconds = 0.0
        """Wall seconds spent rendering and encoding them."""
        self.error: str | None = None
        self._due: deque[tuple[float, Any]] = deque(maxlen=QUEUE)
        self._cond = threading.Condition()
        self._quit = False
        self._next = 0.0
        self._thread: threading.Thread | None = None

    # -- from the loop's thread ------------------------------------------------------------
    def start(self) -> FrameRenderer:
        self._thread = threading.Thread(target=self._main, name="teachrl-pictures", daemon=True)
        self._thread.start()
        return self

    def stop(self, timeout: float = 10.0) -> None:
        """Stop rendering; the view is closed in the renderer's thread."""
        with self._cond:
            self._quit = True
            self._cond.notify()
        if self._thread is not None:
            self._thread.join(timeout)
            self._thread = None

    def play(self, states: Sequence[Any], seconds: float) -> None:
        """Show ``states`` (a motion's states, evenly spaced in time) over the next ``seconds``
        of wall time: state ``n`` of ``N`` at ``(n + 1) / N`` of it, the last at the end."""
        if not states or self.error is not None:
            return
        now = wallclock.monotonic()
        step = max(seconds, 0.0) / len(states)
        with self._cond:
            self._due.extend((now + step * (n + 1), s) for n, s in enumerate(states))
            self._cond.notify()

    def show(self, state: Any) -> None:
        """Show ``state`` as soon as the frame rate allows, dropping anything still to come."""
        if self.error is not None:
            return
        with self._cond:
            self._due.clear()
            self._due.append((wallclock.monotonic(), state))
            self._cond.notify()

    # -- the renderer's thread -------------------------------------------------------------
    def _take(self) -> Any:
        """The newest state that is due, once the frame rate allows one (None: quitting)."""
        with self._cond:
            while not self._quit:
                now = wallclock.monotonic()
                if self._due and self._due[0][0] <= now:
                    if now < self._next:
                        self._cond.wait(self._next - now)
                        continue
                    state = self._due.popleft()[1]
                    while self._due and self._due[0][0] <= now:
                        state = self._due.popleft()[1]  # skipped: no time to show it
                    return state
                self._cond.wait(self._due[0][0] - now if self._due else None)
            return None

    def _main(self) -> None:
        try:
            while True:
                state = self._take()
                if state is None:
                    return
                started = wallclock.monotonic()
                self._next = started + self.period
                try:
                    jpeg = encode_jpeg(self.view.render(state))
                except Exception as exc:  # an OpenGL failure surfaces as many kinds of error
                    self.error = f"the live view cannot render: {type(exc).__name__}: {exc}"
                    if self.on_error is not None:
                        self.on_error(self.error)
                    return
                self.rendered += 1
                self.render_seconds += wallclock.monotonic() - started
                if self.publish is not None:
                    self.publish(jpeg)
        finally:
            self.view.close()
