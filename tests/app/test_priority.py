"""The server's priorities keep their order when the server itself starts at a low priority."""

from __future__ import annotations

import os
import sys
import threading

import pytest

from quadavoid_app.priority import lower_request_handling, lower_this_thread


@pytest.mark.skipif(sys.platform != "linux", reason="nice values per thread are Linux's")
@pytest.mark.parametrize("start", [0, 10, 15])
def test_background_work_stays_below_request_handling(start):
    seen: dict[str, int] = {}

    def in_a_thread() -> None:  # a thread of its own: nice values only go up
        tid = threading.get_native_id()
        os.setpriority(os.PRIO_PROCESS, tid, max(start, os.getpriority(os.PRIO_PROCESS, tid)))
        seen["start"] = os.getpriority(os.PRIO_PROCESS, tid)
        lower_request_handling()
        seen["requests"] = os.getpriority(os.PRIO_PROCESS, tid)
        lower_this_thread()
        seen["background"] = os.getpriority(os.PRIO_PROCESS, tid)

    t = threading.Thread(target=in_a_thread)
    t.start()
    t.join()
    # started at nice 15, the request handling went to 19, the floor the batch jobs were at too
    assert seen["start"] < seen["requests"] < seen["background"], seen
