"""stepping/state_io.py: a declared layout saves the entries it names and loads them
back with their dtypes, checks the required names, and reads states written before an
optional part existed."""

from types import SimpleNamespace

import numpy as np
import pytest

from tetcontact.stepping.base import StepperState
from tetcontact.stepping.state_io import (
    Count,
    Layout,
    Part,
    Saved,
    extend,
    is_set,
    restore,
    save,
    scalar,
    take,
)

LAYOUT = Layout(
    (Saved("u"), Saved("active", dtype=bool), scalar("h_sub")),
    (Count("substeps_total"), Count("relaxations_total", default=0)),
    (Part(is_set("rigid"), Layout((Saved("rigid_q", "rigid.q"),))),
     Part(lambda s: s.previous is not None,
          Layout((Saved("u_previous", get=lambda s: s.previous[0]),
                  scalar("t_previous", "t_prev"))),
          optional=True, absent=lambda s: setattr(s, "previous", None),
          load=lambda s, a: setattr(s, "previous", (a["u_previous"],
                                                    float(a["t_previous"][0]))))))


def _stepper(rigid=True, previous=True):
    return SimpleNamespace(
        step=3, time=0.3, u=np.arange(6.0), active=np.array([True, False]), h_sub=0.05,
        substeps_total=7, relaxations_total=2,
        rigid=SimpleNamespace(q=np.ones(6)) if rigid else None,
        previous=(np.zeros(6), 0.2) if previous else None, t_prev=0.2)


def test_saved_entries_in_declaration_order_and_loaded_back_with_their_dtypes():
    s = save(_stepper(), "x", LAYOUT)
    assert list(s.arrays) == ["u", "active", "h_sub", "rigid_q", "u_previous", "t_previous"]
    assert s.counters == {"substeps_total": 7, "relaxations_total": 2}
    entries = StepperState.from_arrays({k: np.asarray(v) for k, v in s.to_arrays().items()})
    fresh = _stepper(previous=False)
    fresh.u, fresh.step, entries.arrays["active"] = None, 0, np.array([1, 0])
    restore(fresh, entries, "x", LAYOUT)
    assert fresh.active.dtype == bool and fresh.h_sub == 0.05 and fresh.step == 3
    assert np.array_equal(fresh.u, np.arange(6.0)) and fresh.previous[1] == 0.2


def test_an_older_state_without_an_optional_part_or_counter_loads():
    s = save(_stepper(previous=False), "x", LAYOUT)
    del s.counters["relaxations_total"]
    fresh = _stepper()
    restore(fresh, s, "x", LAYOUT)
    assert fresh.previous is None and fresh.relaxations_total == 0


def test_a_missing_required_entry_or_another_tag_is_refused_by_name():
    s = save(_stepper(rigid=False), "x", LAYOUT)
    with pytest.raises(ValueError, match="the state has no array rigid_q"):
        restore(_stepper(), s, "x", LAYOUT)
    with pytest.raises(ValueError, match="formulation 'x', not 'y'"):
        restore(_stepper(rigid=False), s, "y", LAYOUT)


def test_a_wrapper_adds_its_entries_and_takes_them_off_again():
    wrap = Layout((Saved("thermal_temperature", "T"),), (Count("thermal_passes_total",
                                                               "passes"),))
    outer = SimpleNamespace(T=np.full(3, 300.0), passes=4)
    s = extend(save(_stepper(), "x", LAYOUT), outer, wrap)
    back = SimpleNamespace(T=None, passes=0)
    rest = take(s, back, wrap)
    assert back.passes == 4 and np.array_equal(back.T, outer.T)
    assert "thermal_temperature" not in rest.arrays
    assert "thermal_passes_total" not in rest.counters
    with pytest.raises(ValueError, match="no counter thermal_passes_total.*run.thermal"):
        take(rest, back, wrap, " (a run without run.thermal)")
