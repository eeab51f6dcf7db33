"""The viewer's env thread: one private thread that runs every env operation.

An env's EGL context is bound to the thread that made it, and the page is driven from several
threads (Python callers, the background loop, viser's callback threads). Running every env
operation on this one thread means they never race and the context is only ever used where it
was made.
"""

from __future__ import annotations

import logging
import threading
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any, Callable

log = logging.getLogger(__name__)


class EnvThread:
    """A one-thread executor that knows its thread: :meth:`call` from it runs directly (no deadlock)."""

    def __init__(self, name: str = "cpp-mujoco-viewer-env"):
        self._pool = ThreadPoolExecutor(1, thread_name_prefix=name)
        self._thread = self._pool.submit(threading.current_thread).result()

    def call(self, fn: Callable, *args, **kwargs) -> Any:
        """Run ``fn`` on the env thread and return its result (directly when already there)."""
        if threading.current_thread() is self._thread:
            return fn(*args, **kwargs)
        return self._pool.submit(fn, *args, **kwargs).result()

    def submit(self, fn: Callable, *args) -> Future:
        """Queue ``fn`` on the env thread without waiting (for GUI callbacks); errors are logged."""
        def run():
            try:
                fn(*args)
            except Exception:  # a bad click must not kill the viewer
                log.exception("viewer command failed")
        return self._pool.submit(run)

    def shutdown(self) -> None:
        """Finish the queued commands and end the thread."""
        self._pool.shutdown(wait=True)
