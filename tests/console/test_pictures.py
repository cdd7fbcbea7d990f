"""The live view's renderer thread, with a fake view: the newest due state, at most ``fps``."""

from __future__ import annotations

import threading
import time
from typing import Any

import numpy as np

from teachrl.console.pictures import FrameRenderer


class FakeView:
    """Renders a state (an int) as a grey picture of that level; remembers its thread."""

    def __init__(self, fail_on: int | None = None) -> None:
        self.rendered: list[int] = []
        self.threads: set[str] = set()
        self.closed_in: str | None = None
        self.fail_on = fail_on

    def capture(self, frame: Any) -> Any:
        return frame

    def render(self, state: int) -> np.ndarray:
        if state == self.fail_on:
            raise RuntimeError("no OpenGL")
        self.threads.add(threading.current_thread().name)
        self.rendered.append(state)
        return np.full((24, 32, 3), state, dtype=np.uint8)

    def on_motion(self, callback: Any) -> None:
        pass

    def close(self) -> None:
        self.closed_in = threading.current_thread().name


def _until(check: Any, timeout: float = 5.0) -> None:
    deadline = time.monotonic() + timeout
    while not check() and time.monotonic() < deadline:
        time.sleep(0.01)


def test_states_are_rendered_off_the_callers_thread_once_each_and_in_order() -> None:
    view, published = FakeView(), []
    pictures = FrameRenderer(view, fps=50, publish=published.append).start()
    pictures.play([1, 2, 3], 0.3)
    _until(lambda: len(published) == 3)
    pictures.stop()
    assert view.rendered == [1, 2, 3]
    assert view.threads == {"teachrl-pictures"} and view.closed_in == "teachrl-pictures"
    assert all(p[:2] == b"\xff\xd8" for p in published)  # JPEG, the bytes every tab is sent


def test_states_it_has_no_time_for_are_skipped_for_the_newest() -> None:
    view = FakeView()
    pictures = FrameRenderer(view, fps=5, publish=lambda jpeg: None).start()
    start = time.monotonic()
    pictures.play(list(range(40)), 0.4)  # 100 states a second, 5 pictures a second at most
    _until(lambda: 39 in view.rendered)
    elapsed = time.monotonic() - start
    pictures.stop()
    assert view.rendered[-1] == 39 and view.rendered == sorted(view.rendered)
    assert len(view.rendered) <= 2 + elapsed * 5


def test_show_drops_what_is_still_to_come() -> None:
    view = FakeView()
    pictures = FrameRenderer(view, fps=50, publish=lambda jpeg: None).start()
    pictures.play([1, 2, 3], 5.0)
    pictures.show(9)
    _until(lambda: 9 in view.rendered)
    time.sleep(0.1)
    pictures.stop()
    assert view.rendered == [9]


def test_a_failing_view_is_reported_once_and_stops() -> None:
    view, errors = FakeView(fail_on=2), []
    pictures = FrameRenderer(view, fps=50, on_error=errors.append).start()
    pictures.play([1, 2, 3], 0.1)
    _until(lambda: bool(errors))
    pictures.stop()
    assert view.rendered == [1] and len(errors) == 1 and "no OpenGL" in errors[0]
    assert pictures.error == errors[0] and view.closed_in == "teachrl-pictures"
