"""Command line: argument parsing only; the work is done by the pipeline's modules.

Exit codes: 0 done; 1 internal error (a bug); 2 bad input (one line on stderr beginning
``tetcontact: error:``); 3 a physical or numerical failure or an I/O error stopped the run
(completed steps kept); 130 interrupted (SIGINT/SIGTERM). See docs/reliability.md.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import re
import signal
import sys
import traceback
from pathlib import Path

__all__ = ["main"]


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, exit 2, like every other input error
        self.exit(2, f"tetcontact: error: {message} (command line)\n")


def _cmd_run(args: argparse.Namespace) -> int:
    from tetcontact.parallel.run import mpi_world_rank, mpi_world_size

    if mpi_world_size() > 1 and mpi_world_rank() > 0:  # rank 0 prints, the others are quiet
        from tetcontact.parallel.ranks import exit_code_of

        try:
            return _run_command(args)
        except BaseException as exc:  # noqa: BLE001 - the same failure rank 0 reports
            # a failure before the ranks' channel exists (e.g. the scenario, the same on
            # every rank) is rank 0's to print: a worker that exited first would have
            # mpirun stop rank 0 before it printed its line. mpirun stops this rank
            # (SIGTERM) once rank 0 has exited: ignored here, or this quiet rank would
            # print "interrupted" after rank 0's line
            import time

            code = exit_code_of(exc)
            for sig in (signal.SIGTERM, signal.SIGINT):
                with contextlib.suppress(ValueError):  # not the main thread
                    signal.signal(sig, signal.SIG_IGN)
            time.sleep(1.0)
            return code
    return _run_command(args)


def _run_command(args: argparse.Namespace) -> int:
    from tetcontact.scenario import load_scenario, with_solver
    from tetcontact.stepping.run import run_scenario

    if args.resume and args.overwrite:
        from tetcontact.errors import InputError

        raise InputError("--resume and --overwrite contradict each other; give one "
                         "(command line)")
    scenario = load_scenario(args.scenario)
    if args.solver is not None:
        scenario = with_solver(scenario, args.solver)
    out = Path(args.output) if args.output else Path("results") / Path(args.scenario).stem
    _check_out_name(out)
    from tetcontact.parallel.run import mpi_world_size

    if mpi_world_size() > 1:  # under mpirun -n P (docs/scaling.md)
        from tetcontact.parallel.run import run_distributed

        outcome = run_distributed(scenario, out, overwrite=args.overwrite, quiet=args.quiet,
                                  resume=args.resume, threads=args.threads)
        if isinstance(outcome, int):  # ranks other than 0: rank 0 prints
            return outcome
    else:
        outcome = run_scenario(scenario, out, overwrite=args.overwrite, quiet=args.quiet,
                               resume=args.resume, threads=args.threads)
    if not args.quiet:
        s = outcome.summary
        f = s["final_force"]
        print(f"done: {outcome.steps_completed} steps, final contact force "
              f"({f[0]:.4g}, {f[1]:.4g}, {f[2]:.4g}) N, results in {out}")
    return 0


def _positive_int(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if n < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return n


def _check_out_name(out: Path) -> None:
    from tetcontact.errors import InputError
    from tetcontact.io.paths import name_too_long_reason

    reason = name_too_long_reason(out)
    if reason:
        raise InputError(f"output directory {reason} ({out})")


def _cmd_validate(args: argparse.Namespace) -> int:
    from tetcontact.validation import run_validation

    out = Path(args.output)
    _check_out_name(out)

    def show(check) -> None:
        print(f"{'pass' if check.passed else 'FAIL'}  {check.name}: {check.detail}", flush=True)

    report = run_validation(out, quick=args.quick, overwrite=args.overwrite, on_check=show)
    failed = [c for c in report.checks if not c.passed]
    print(f"{len(report.checks) - len(failed)} of {len(report.checks)} checks passed; "
          f"report: {report.path}")
    if failed:
        from tetcontact.errors import RunFailure

        raise RunFailure(f"{len(failed)} validation check(s) failed: "
                         f"{', '.join(c.name for c in failed)} (see {report.path})")
    return 0


def _build_parser() -> argparse.ArgumentParser:
    from tetcontact import __version__
    from tetcontact.scenario import SOLVERS

    p = _Parser(prog="tetcontact",
                description="Contact between 3D bodies with independent tetrahedral meshes "
                            "(a deformable source against a rigid target). SI units "
                            "everywhere. Exit codes: 0 done, 1 internal error, 2 bad input, "
                            "3 the run failed, 130 interrupted.")
    p.add_argument("--version", action="version", version=f"tetcontact {__version__}")
    p.add_argument("--debug", action="store_true",
                   help="show tracebacks (accepted anywhere on the command line)")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    r = sub.add_parser(
        "run", help="run a scenario (TOML)",
        description="Run a contact scenario (TOML, see docs/scenario.md) and write VTU "
                    "results, history.csv, summary.json and figures into the output folder. "
                    "Every completed step is kept; an interrupted run continues with "
                    "--resume.")
    r.add_argument("scenario", help="scenario file (.toml)")
    r.add_argument("-o", "--output", metavar="OUT",
                   help="output folder (default results/<scenario file stem>)")
    r.add_argument("--overwrite", action="store_true",
                   help="replace tetcontact's results in an existing output folder "
                        "(default: refuse a non-empty folder)")
    r.add_argument("--resume", action="store_true",
                   help="continue the interrupted run in the output folder (default: start "
                        "a new run)")
    r.add_argument("--solver", choices=SOLVERS, metavar="NAME",
                   help="linear solver, overriding the scenario's run.solver: "
                        f"{', '.join(SOLVERS)} (default: the scenario's, itself 'auto')")
    r.add_argument("--threads", type=_positive_int, metavar="N",
                   help="threads of the compiled kernels, overriding the scenario's "
                        "run.threads (default: TETCONTACT_THREADS, NUMBA_NUM_THREADS, else "
                        "the free cores: those available less the ones other jobs keep "
                        "busy, re-checked between steps; the results are the same for "
                        "any count)")
    r.add_argument("--quiet", action="store_true",
                   help="no progress bar or summary line; warnings are still printed "
                        "(default: both, on stderr/stdout)")
    r.set_defaults(func=_cmd_run)

    v = sub.add_parser(
        "validate", help="run the validation suite, write a report",
        description="Run the validation cases (contact patch test, Hertz contact on a "
                    "plane and a sphere, convergence, the two-balls example with both "
                    "formulations, finite strain, two deformable bodies by mortar, "
                    "thermal contact, moving and load-controlled rigid bodies, the flat "
                    "punch, friction between bodies and at finite strain), print "
                    "pass/fail per check and write validation.md with its figures. The "
                    "full suite (37 checks) takes about 15 min on 2 cores, --quick a "
                    "few minutes.")
    v.add_argument("-o", "--output", default="validation", metavar="DIR",
                   help="folder for validation.md and its figures (default ./validation; "
                        "created, must not hold a report unless --overwrite)")
    v.add_argument("--overwrite", action="store_true",
                   help="replace an existing report in DIR (default: refuse)")
    v.add_argument("--quick", action="store_true",
                   help="coarse meshes and fewer cases (default: the full suite)")
    v.set_defaults(func=_cmd_validate)

    from tetcontact.cli_mesh import add_mesh_commands

    add_mesh_commands(sub)
    return p


def _one_line(text: str) -> str:
    return " ".join(str(text).split()) or "(no message)"


# Library messages name Python keywords (``overwrite=True``); on the command line they are
# options.
def _cli_words(text: str) -> str:
    """A library message in command-line terms: ``overwrite=True`` -> ``--overwrite``."""
    return re.sub(r"\b(overwrite|resume)=True\b", r"--\1", text)


def _sigterm_as_interrupt(signum, frame):
    raise KeyboardInterrupt


def _quiet_broken_pipe() -> int:
    """stdout's reader went away (``| head``): stop without a message."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())  # so that the exit-time flush is silent
    except (OSError, ValueError):
        pass
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``tetcontact`` command; returns the exit code.

    Every error is one line on stderr, ``tetcontact: error: <what> (<where>)``; ``--debug``
    (anywhere on the command line) adds the traceback.
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv
    argv = [a for a in argv if a != "--debug"]
    old_term = None
    try:  # SIGTERM stops like Ctrl-C (exit 130), in every subcommand
        old_term = signal.signal(signal.SIGTERM, _sigterm_as_interrupt)
    except ValueError:  # not the main thread
        pass
    try:
        return _main(argv, debug)
    finally:
        if old_term is not None:
            signal.signal(signal.SIGTERM, old_term)


def _main(argv: list[str], debug: bool) -> int:
    from tetcontact.errors import TetcontactError

    try:
        args = _build_parser().parse_args(argv)
        code = int(args.func(args) or 0)
        sys.stdout.flush()  # a closed pipe shows here, not at interpreter exit
        return code
    except SystemExit as exc:  # argparse: --help, --version, usage errors (already printed)
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
    except BrokenPipeError:
        return _quiet_broken_pipe()
    except TetcontactError as exc:
        if debug:
            traceback.print_exc()
        print(f"tetcontact: error: {_cli_words(_one_line(exc))}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        if debug:
            traceback.print_exc()
        print("tetcontact: error: interrupted", file=sys.stderr)
        return 130
    except MemoryError:
        if debug:
            traceback.print_exc()
        print("tetcontact: error: out of memory (try a coarser mesh)", file=sys.stderr)
        return 3
    except Exception as exc:  # a bug: still one line unless --debug
        if debug:
            traceback.print_exc()
        print(f"tetcontact: error: internal error: {type(exc).__name__}: {_one_line(exc)} "
              "(rerun with --debug for the traceback)", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
