"""Runs shared by the reliability tests: each is computed once per session and only read
(or copied) by the tests, so that the tests which compare to the same uninterrupted run,
or damage the same interrupted one, do not each recompute it."""

from __future__ import annotations

import contextlib
import io
import shutil
from pathlib import Path

import numpy as np
import pytest
from reliability_cases import write_case

from tetcontact.cli import main


def _main(argv: list[str]) -> tuple[int, str]:
    """``main(argv)`` with its stderr kept here: these runs start inside a test, whose
    ``capsys`` must see only the test's own runs."""
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        code = main(argv)
    return code, err.getvalue()


@pytest.fixture(scope="session")
def case_reference(tmp_path_factory):
    """``case_reference(text)``: OUT of one uninterrupted in-process run of the scenario
    ``text`` (the same folder for the same text; read it, never write to it)."""
    runs: dict[str, Path] = {}

    def get(text: str) -> Path:
        if text not in runs:
            folder = tmp_path_factory.mktemp("reference")
            case = write_case(folder, text)
            # a fixed global generator, so that a test rerunning with another seed
            # (test_two_runs_are_identical) compares two different generator states
            np.random.seed(1)  # noqa: NPY002
            code, err = _main(["run", str(case), "-o", str(folder / "out"), "--quiet"])
            assert code == 0, err
            runs[text] = folder / "out"
        return runs[text]

    return get


@pytest.fixture(scope="session")
def _interrupted_runs(tmp_path_factory):
    """``get(text, stop)``: OUT of one in-process run of ``text`` interrupted (as a signal
    would) when step ``stop`` began, computed once per session."""
    import tetcontact.stepping.run as run

    runs: dict[tuple[str, int], Path] = {}

    def get(text: str, stop: int) -> Path:
        if (text, stop) not in runs:
            folder = tmp_path_factory.mktemp("interrupted")
            case = write_case(folder, text)
            begin = run.begin_step

            def begin_or_stop(stepper, k):
                if k == stop:
                    raise KeyboardInterrupt
                begin(stepper, k)

            with pytest.MonkeyPatch.context() as mp:
                mp.setattr(run, "begin_step", begin_or_stop)
                code, err = _main(["run", str(case), "-o", str(folder / "out"), "--quiet"])
            assert code == 130 and "interrupted" in err, err
            runs[text, stop] = folder / "out"
        return runs[text, stop]

    return get


@pytest.fixture
def interrupted_copy(tmp_path, _interrupted_runs):
    """``interrupted_copy(text, stop) -> (case, out)``: a private copy, in ``tmp_path``, of
    the case file and of the OUT of the run of ``text`` interrupted when step ``stop``
    began (free to damage and to resume)."""

    def copy(text: str, stop: int) -> tuple[str, Path]:
        case = write_case(tmp_path, text)
        out = tmp_path / "out"
        shutil.copytree(_interrupted_runs(text, stop), out)
        return str(case), out

    return copy
