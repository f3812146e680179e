"""The one-slot mailbox between the predictor node's callbacks and its workers."""
import threading
import time

from causal_predict_ros.nodes.newest import Newest

WAIT = 10.0   # s: the deadline for the worker thread to get to something; failing, never hanging


def _wait_until(condition, what: str, timeout: float = WAIT) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, f"timed out after {timeout:.0f} s waiting for {what}"
        time.sleep(0.001)


def test_an_unread_item_is_replaced_and_counted():
    box = Newest()
    box.put(1)
    box.put(2)
    box.put(3)
    assert box.take() == 3 and box.skipped == 2
    box.put(4)
    assert box.take() == 4 and box.skipped == 2


def test_take_waits_for_an_item_and_close_releases_it():
    box, got = Newest(), []

    def work():
        while (item := box.take()) is not None:
            got.append(item)
    worker = threading.Thread(target=work, daemon=True)     # a hung take() cannot keep pytest from exiting
    worker.start()
    box.put("a")
    _wait_until(lambda: got == ["a"], 'the worker to take "a"')      # taken before the next item comes
    box.put("b")
    _wait_until(lambda: got == ["a", "b"], 'the worker to take "b"')
    assert box.skipped == 0
    box.close()
    worker.join(timeout=WAIT)
    assert not worker.is_alive(), "close() did not release the waiting take()"
    assert got == ["a", "b"]
