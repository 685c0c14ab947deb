"""The thread count changes no bit of a run: 1 and 2 threads give the same files, and a
run interrupted at one count and resumed at another equals the uninterrupted one."""

from __future__ import annotations

import contextlib
import io
import json
from pathlib import Path

import pytest
from reliability_cases import CASE, history_rows, run_main, write_case
from test_resume import _interrupt_at, assert_same_results

from tetcontact.solve import smoothers

# 2000 block rows (MULTICOLOUR_MIN_ROWS) are more than these coarse meshes have: every
# level sweeps colour by colour here, so the parallel sweeps are what is compared
FINE = CASE.replace("size = 0.02 }", "size = 0.012 }")


def _case(formulation: str, element: str) -> str:
    text = FINE if element == "tet4" else CASE
    return (text.replace('solver = "superlu"', 'solver = "amg"')
            .replace('formulation = "paper"', f'formulation = "{formulation}"')
            .replace('element = "tet4"', f'element = "{element}"')
            .replace("steps = 4", "steps = 2"))


@pytest.fixture(autouse=True)
def _multicolour_everywhere(monkeypatch):
    monkeypatch.setattr(smoothers, "MULTICOLOUR_MIN_ROWS", 1)


@pytest.fixture(scope="module")
def fixed_count_run(tmp_path_factory):
    """``fixed_count_run(formulation, element, threads) -> OUT``: one uninterrupted
    in-process run of ``_case(formulation, element)`` at ``--threads threads`` (multicolour
    sweeps everywhere), made once per module and shared by the tests comparing to it."""
    from tetcontact.cli import main

    runs: dict[tuple[str, str, int], Path] = {}

    def get(formulation: str, element: str, threads: int) -> Path:
        key = (formulation, element, threads)
        if key not in runs:
            folder = tmp_path_factory.mktemp(f"{formulation}-{element}-{threads}")
            case = str(write_case(folder, _case(formulation, element)))
            with pytest.MonkeyPatch.context() as mp:
                mp.setattr(smoothers, "MULTICOLOUR_MIN_ROWS", 1)
                err = io.StringIO()  # kept from the capsys of the test that asked first
                with contextlib.redirect_stderr(err):
                    code = main(["run", case, "-o", str(folder / "out"), "--quiet",
                                 "--threads", str(threads)])
                assert code == 0, err.getvalue()
            runs[key] = folder / "out"
        return runs[key]

    return get


@pytest.mark.parametrize(("formulation", "element"), [
    ("paper", "tet4"), ("paper", "tet10"), ("frictionless", "tet4"), ("frictionless", "tet10")])
def test_one_and_two_threads_give_the_same_bits(fixed_count_run, formulation, element):
    one = fixed_count_run(formulation, element, 1)
    two = fixed_count_run(formulation, element, 2)
    assert_same_results(one, two)
    assert any(float(r[2]) > 0 for r in history_rows(one))  # contact happened
    threads = json.loads((two / "summary.json").read_text())["threads"]
    assert threads["source"] == "--threads" and threads["requested"] == 2


def test_resume_with_another_thread_count_is_bitwise(tmp_path, capsys, monkeypatch,
                                                    fixed_count_run):
    case = str(write_case(tmp_path, _case("paper", "tet4")))
    ref, out = str(fixed_count_run("paper", "tet4", 2)), str(tmp_path / "out")
    _interrupt_at(monkeypatch, 2)  # steps 1 done, 2 to go
    assert run_main(["run", case, "-o", out, "--quiet", "--threads", "2"], capsys)[0] == 130
    monkeypatch.undo()
    monkeypatch.setattr(smoothers, "MULTICOLOUR_MIN_ROWS", 1)
    assert run_main(["run", case, "-o", out, "--quiet", "--resume", "--threads", "1"],
                    capsys)[0] == 0
    assert_same_results(Path(out), Path(ref))


def test_a_count_that_follows_the_load_changes_no_bit(tmp_path, capsys, monkeypatch,
                                                     fixed_count_run):
    """The default count (the free cores) is re-checked between steps: a run whose count
    goes 2, 1, 2 with the load gives the files of a run at one fixed count."""
    from tetcontact.solve import threads

    if threads.max_threads() < 2:
        pytest.skip("Numba started with one thread")
    case = str(write_case(tmp_path, _case("paper", "tet4")))
    ref, out = fixed_count_run("paper", "tet4", 1), tmp_path / "out"
    taken = iter([0, 1, 0, 1, 0, 1, 0])
    monkeypatch.delenv("TETCONTACT_THREADS", raising=False)
    monkeypatch.delenv("NUMBA_NUM_THREADS", raising=False)
    monkeypatch.setattr(threads, "available_cores", lambda: 2)
    monkeypatch.setattr(threads, "busy_cores", lambda: next(taken))
    monkeypatch.setattr(threads, "ADAPT_INTERVAL", 0.0)
    assert run_main(["run", case, "-o", str(out), "--quiet"], capsys)[0] == 0
    assert_same_results(out, ref)
    info = json.loads((out / "summary.json").read_text())["threads"]
    assert info["source"] == "cores" and info["busy_cores"] == 0
    assert info["counts"] == [2, 1]
