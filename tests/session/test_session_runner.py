"""The real-time loop's thread: stopping it waits for a tick in progress, but not for a kernel
still being compiled or loaded (which cannot be interrupted and has nothing to finish)."""

from __future__ import annotations

import threading

from conftest import wait_until

from quadavoid_app.session.runner import Runner


def _runner(warm_up):
    return Runner(tick=lambda dt: False, playing=lambda: False, publish=lambda: None,
                  warm_up=warm_up, publish_rate=30.0)


def _joins(runner: Runner) -> list[float | None]:
    """Record the joins of the runner's thread (the real join still runs)."""
    thread = runner._thread
    assert thread is not None
    calls: list[float | None] = []
    real = thread.join

    def join(timeout: float | None = None) -> None:
        calls.append(timeout)
        real(timeout)

    thread.join = join  # type: ignore[method-assign]
    return calls


def test_a_stop_during_the_kernels_loading_does_not_wait_for_it():
    loading, release = threading.Event(), threading.Event()

    def warm_up():
        loading.set()
        release.wait(30.0)

    runner = _runner(warm_up)
    runner.start()
    thread = runner._thread
    joins = _joins(runner)
    assert loading.wait(30.0)
    runner.stop()
    assert joins == []
    assert thread is not None and thread.is_alive()  # still loading; a daemon, it ends with us
    release.set()
    thread.join(30.0)
    assert not thread.is_alive()  # once loaded it sees the stop and does not play


def test_a_stop_once_loaded_waits_for_the_loop():
    ready = threading.Event()
    runner = _runner(ready.set)
    runner.start()
    thread = runner._thread
    joins = _joins(runner)
    wait_until(lambda: ready.is_set() and not runner._warming, what="the kernel loaded")
    runner.stop()
    assert joins == [5.0]
    assert thread is not None and not thread.is_alive()
