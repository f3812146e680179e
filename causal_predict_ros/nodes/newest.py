"""A one-slot mailbox between a callback and a worker thread: only the newest item waits.

Putting an item while an older one is still unread replaces it and counts it as skipped, so a worker
that is slower than its input always takes the freshest work and never a queue of stale items.
"""
from __future__ import annotations

import threading


class Newest:
    def __init__(self):
        self._item = None
        self._cond = threading.Condition()
        self._closed = False
        self.skipped = 0

    def put(self, item) -> None:
        with self._cond:
            if self._item is not None:
                self.skipped += 1
            self._item = item
            self._cond.notify()

    def take(self):
        """Block until an item is there and return it; None once the mailbox is closed."""
        with self._cond:
            while self._item is None and not self._closed:
                self._cond.wait()
            if self._closed:
                return None
            item, self._item = self._item, None
            return item

    def close(self) -> None:
        with self._cond:
            self._closed = True
            self._cond.notify_all()
