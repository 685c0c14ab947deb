"""Fixtures shared by the test folders."""

import pytest


@pytest.fixture
def stop_before_step(monkeypatch):
    """``stop_before_step(k, only=None)``: the run's ``begin_step`` raises
    ``KeyboardInterrupt`` before step ``k`` (a run interrupted as a signal stops it; with
    ``only``, just for the steppers ``only(stepper)`` accepts); returns a callable that
    puts the original back (for the resume)."""
    import tetcontact.stepping.run as run_module

    begin = run_module.begin_step

    def patch(k_stop: int, only=None):
        def stop(stepper, k):
            if k == k_stop and (only is None or only(stepper)):
                raise KeyboardInterrupt
            begin(stepper, k)

        monkeypatch.setattr(run_module, "begin_step", stop)
        return lambda: monkeypatch.setattr(run_module, "begin_step", begin)

    return patch
