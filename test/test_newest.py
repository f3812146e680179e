"""The one-slot mailbox between the predictor node's callbacks and its workers."""
import threading

from causal_predict_ros.nodes.newest import Newest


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
    worker = threading.Thread(target=lambda: got.extend(iter(box.take, None)))
    worker.start()
    box.put("a")
    while box._item is not None:       # the worker has taken "a" before the next item comes
        pass
    box.put("b")
    while box._item is not None:
        pass
    box.close()
    worker.join(timeout=10)
    assert not worker.is_alive() and got == ["a", "b"]
