"""The thread count of the compiled kernels: where it comes from, its checks."""

import os
import subprocess
import sys
import time

import numba
import pytest

from tetcontact.errors import InputError
from tetcontact.solve import threads as threads_module
from tetcontact.solve.threads import (
    LoadFollower,
    available_cores,
    busy_cores,
    choose_threads,
    max_threads,
    using_threads,
)


def test_requested_count_wins_over_the_environment():
    env = {"TETCONTACT_THREADS": "2", "NUMBA_NUM_THREADS": "2"}
    c = choose_threads(1, "--threads", env)
    assert (c.threads, c.requested, c.source) == (1, 1, "--threads")


def test_environment_order_then_cores():
    assert choose_threads(None, "run.threads",
                          {"TETCONTACT_THREADS": "1", "NUMBA_NUM_THREADS": "2"}).source \
        == "TETCONTACT_THREADS"
    c = choose_threads(None, "run.threads", {"NUMBA_NUM_THREADS": "1"})
    assert (c.threads, c.source) == (1, "NUMBA_NUM_THREADS")
    c = choose_threads(None, "run.threads", {}, busy=0)
    assert c.source == "cores"
    assert c.requested == available_cores()
    assert c.threads == min(available_cores(), max_threads())


def test_the_default_leaves_the_cores_other_jobs_keep_busy():
    cores = available_cores()
    for taken in range(cores + 3):
        c = choose_threads(None, "run.threads", {}, busy=taken)
        assert c.threads == max(1, min(cores - taken, max_threads()))
        assert c.as_dict()["busy_cores"] == taken and c.adaptive
    # an explicit count is kept whatever the load
    c = choose_threads(2, "--threads", {}, busy=cores)
    assert c.threads == min(2, max_threads()) and not c.adaptive
    assert c.adapt(busy=cores) == c.threads and "busy_cores" not in c.as_dict()
    c = choose_threads(None, "run.threads", {"TETCONTACT_THREADS": "2"}, busy=cores)
    assert c.threads == min(2, max_threads()) and not c.adaptive


def test_busy_cores_counts_a_busy_loop_and_not_this_process():
    loop = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        time.sleep(0.3)
        assert busy_cores() >= (1 if available_cores() == os.cpu_count() else 0)
    finally:
        loop.kill()
        loop.wait()


def test_the_follower_rechecks_between_steps(monkeypatch):
    if max_threads() < 2:
        pytest.skip("Numba started with one thread")
    taken = iter([0, 1, 0])
    monkeypatch.setattr(threads_module, "busy_cores", lambda: next(taken))
    monkeypatch.setattr(threads_module, "available_cores", lambda: 2)
    choice = choose_threads(None, "run.threads", {})
    assert choice.threads == 2
    follower = LoadFollower(choice, interval=0.0)
    seen = []
    with using_threads(choice.threads):
        for _ in range(2):
            follower.before_step()
            seen.append(numba.get_num_threads())
    assert seen == [1, 2] and follower.counts == [2, 1]
    # an explicit choice is never changed
    fixed = LoadFollower(choose_threads(2, "--threads", {}), interval=0.0)
    with using_threads(2):
        fixed.before_step()
        assert numba.get_num_threads() == 2


def test_a_request_beyond_numba_is_clamped_and_recorded():
    c = choose_threads(max_threads() + 7, "run.threads", {})
    assert c.threads == max_threads() and c.requested == max_threads() + 7
    assert c.as_dict() == {"threads": c.threads, "requested": c.requested,
                           "source": "run.threads"}


@pytest.mark.parametrize("bad", ["0", "-1", "two", "1.5"])
def test_bad_environment_value_is_one_input_error(bad):
    with pytest.raises(InputError, match="TETCONTACT_THREADS must be a positive integer"):
        choose_threads(None, "run.threads", {"TETCONTACT_THREADS": bad})


def test_using_threads_restores_the_count():
    before = numba.get_num_threads()
    with using_threads(1):
        assert numba.get_num_threads() == 1
    assert numba.get_num_threads() == before


def test_run_threads_key_is_parsed():
    from tetcontact.scenario import parse_scenario

    doc = {"run": {"formulation": "paper", "dt": 1.0, "steps": 1, "threads": 3},
           "target": {"mesh": {"shape": "box", "lower": [-0.03, -0.03, -0.01],
                               "upper": [0.03, 0.03, 0.0], "size": 0.01}},
           "source": {"mesh": {"shape": "sphere", "center": [0.0, 0.0, 0.02],
                               "radius": 0.02, "size": 0.01},
                      "material": {"E": 1e7, "nu": 0.3},
                      "boundary": [{"select": {"group": "all"},
                                    "velocity": {"z": -1e-4}}]}}
    assert parse_scenario(doc).run.threads == 3
    doc["run"]["threads"] = 0
    with pytest.raises(InputError, match="run.threads"):
        parse_scenario(doc)
