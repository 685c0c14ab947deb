"""Phase timers: nested phases are counted once."""

import time

from tetcontact.stepping.common import Timers


def test_nested_phase_time_is_left_out_of_the_enclosing_phase():
    t = Timers()
    t0 = time.perf_counter()
    with t.phase("pattern"):
        time.sleep(0.02)
        with t.phase("assembly"):
            time.sleep(0.05)
        with t.phase("pattern"):  # the same name nested is counted once too
            time.sleep(0.01)
    wall = time.perf_counter() - t0
    s = t.seconds
    assert 0.05 <= s["assembly"] < 0.05 + 0.04
    assert 0.03 <= s["pattern"] < 0.03 + 0.04
    assert abs(s["pattern"] + s["assembly"] - wall) < 1e-3
    with t.phase("assembly"):
        pass
    assert set(t.as_dict()) == {"assembly", "pattern"}
