"""engine.flight.SingleFlight: one run per key at a time, its outcome shared, nothing kept after."""
import threading
import time
from concurrent.futures import ThreadPoolExecutor

import pytest

from engine.flight import SingleFlight


def _together(n, fn):
    go = threading.Barrier(n)
    out, errors = [None] * n, [None] * n

    def one(i):
        go.wait()
        try:
            out[i] = fn()
        except Exception as e:
            errors[i] = e

    threads = [threading.Thread(target=one, args=(i,)) for i in range(n)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    return out, errors


def test_concurrent_callers_of_a_key_share_one_run():
    flights, calls = SingleFlight(), []

    def work():
        calls.append(1)
        time.sleep(0.2)
        return object()

    out, errors = _together(20, lambda: flights.run("k", work))
    assert errors == [None] * 20 and len(calls) == 1
    assert len({id(result) for result, _ in out}) == 1, "every caller gets the one result"
    assert sum(leader for _, leader in out) == 1 and flights.joined == 19
    assert len(flights) == 0, "a finished run is forgotten"
    assert flights.run("k", lambda: 7) == (7, True), "the next call runs again"


def test_an_exception_reaches_every_caller_and_is_not_kept():
    flights = SingleFlight()

    def fail():
        time.sleep(0.2)
        raise ValueError("boom")

    _, errors = _together(8, lambda: flights.run("k", fail))
    assert all(isinstance(e, ValueError) and str(e) == "boom" for e in errors)
    assert len(flights) == 0
    assert flights.run("k", lambda: "fine") == ("fine", True)


def test_different_keys_run_side_by_side():
    flights = SingleFlight()
    both = threading.Barrier(2, timeout=5)  # each run waits for the other: they must overlap
    out, errors = _together(2, lambda: flights.run(threading.get_ident(), lambda: both.wait() + 1))
    assert errors == [None, None] and all(leader for _, leader in out)


def test_join_keeps_an_executor_run_in_flight_until_it_is_done():
    """As the store's renders: a caller that stopped waiting leaves the run going, and the next
    caller joins it rather than starting another."""
    flights, release, started = SingleFlight(), threading.Event(), []
    with ThreadPoolExecutor(2) as pool:
        def start():
            started.append(1)
            return pool.submit(lambda: release.wait(5) and "done")

        first, led = flights.join("view", start)
        assert led
        with pytest.raises(TimeoutError):
            first.result(timeout=0.05)  # the caller gives up; the run goes on
        second, led_again = flights.join("view", start)
        assert second is first and not led_again and len(started) == 1
        release.set()
        assert second.result(timeout=5) == "done"
    deadline = time.monotonic() + 2
    while len(flights) and time.monotonic() < deadline:  # its done-callback runs on the pool thread
        time.sleep(0.01)
    assert len(flights) == 0
