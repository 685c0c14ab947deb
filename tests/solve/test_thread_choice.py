"""The thread count of the compiled kernels: where it comes from, its checks."""

import numba
import pytest

from tetcontact.errors import InputError
from tetcontact.solve.threads import available_cores, choose_threads, max_threads, using_threads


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
    c = choose_threads(None, "run.threads", {})
    assert c.source == "cores"
    assert c.requested == available_cores()
    assert c.threads == min(available_cores(), max_threads())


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
