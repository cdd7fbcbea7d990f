"""Pool workers that end with the process that started them.

A process pool's workers wait on a queue for work; when the main process is killed with
SIGKILL it cannot tell them to stop, and they (and multiprocessing's resource tracker, which
waits for them) would wait for ever. :func:`die_with_parent`, run in each worker as the pool's
initializer, ends the worker as soon as its parent is gone: through the kernel's parent-death
signal on Linux, and on every system through a watcher thread that notices the parent change.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import signal
import sys
import threading

PR_SET_PDEATHSIG = 1
"""``prctl`` option: the signal a process gets when its parent dies (Linux)."""
POLL_SECONDS = 1.0
"""How often the watcher looks at the parent (where the kernel signal is not available)."""


def _parent_death_signal() -> bool:
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        return bool(libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0) == 0)
    except (OSError, AttributeError):
        return False


def die_with_parent(parent: int | None = None) -> None:
    """End this process (a pool worker) when ``parent`` (default: the current parent) dies."""
    parent = os.getppid() if parent is None else parent
    _parent_death_signal()
    # The kernel signal follows the parent *thread* and can be missing (other systems,
    # sandboxes): a watcher that sees the process re-parented covers every case.
    if os.getppid() != parent:  # the parent died before the signal was armed
        os._exit(1)

    def watch() -> None:
        while True:
            threading.Event().wait(POLL_SECONDS)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watch, name="die-with-parent", daemon=True).start()
