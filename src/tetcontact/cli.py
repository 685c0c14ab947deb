"""Command line: argument parsing only; the work is done by the pipeline's modules.

Exit codes: 0 done; 1 internal error (a bug); 2 bad input (one line on stderr beginning
``tetcontact: error:``); 3 a physical or numerical failure or an I/O error stopped the run
(completed steps kept); 130 interrupted (SIGINT/SIGTERM). See docs/reliability.md.
"""

from __future__ import annotations

import argparse
import sys
import traceback
from pathlib import Path

__all__ = ["main"]


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, exit 2, like every other input error
        self.exit(2, f"tetcontact: error: {message} (command line)\n")


def _cmd_run(args: argparse.Namespace) -> int:
    from tetcontact.scenario import load_scenario
    from tetcontact.stepping.run import run_scenario

    scenario = load_scenario(args.scenario)
    out = Path(args.output) if args.output else Path("results") / Path(args.scenario).stem
    outcome = run_scenario(scenario, out, overwrite=args.overwrite, quiet=args.quiet,
                           resume=args.resume)
    if not args.quiet:
        s = outcome.summary
        f = s["final_force"]
        print(f"done: {outcome.steps_completed} steps, final contact force "
              f"({f[0]:.4g}, {f[1]:.4g}, {f[2]:.4g}) N, results in {out}")
    return 0


def _cmd_validate(args: argparse.Namespace) -> int:
    from tetcontact.validation import run_validation

    run_validation(Path(args.output), quick=args.quick)
    return 0


def _build_parser() -> argparse.ArgumentParser:
    from tetcontact import __version__

    p = _Parser(prog="tetcontact",
                description="Contact between 3D bodies with independent tetrahedral meshes.")
    p.add_argument("--version", action="version", version=f"tetcontact {__version__}")
    p.add_argument("--debug", action="store_true", help="show tracebacks")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    r = sub.add_parser("run", help="run a scenario (TOML)")
    r.add_argument("scenario", help="scenario file (.toml)")
    r.add_argument("-o", "--output", help="output folder (default results/<scenario stem>)")
    r.add_argument("--overwrite", action="store_true", help="replace an existing output folder")
    r.add_argument("--resume", action="store_true", help="continue an interrupted run")
    r.add_argument("--quiet", action="store_true", help="no progress bar or summary line "
                   "(warnings are still printed)")
    r.set_defaults(func=_cmd_run)

    v = sub.add_parser("validate", help="run the validation suite, write docs/validation.md")
    v.add_argument("-o", "--output", default="docs", help="folder for validation.md and figures")
    v.add_argument("--quick", action="store_true", help="coarse meshes only")
    v.set_defaults(func=_cmd_validate)

    from tetcontact.cli_mesh import add_mesh_commands

    add_mesh_commands(sub)
    return p


def _one_line(text: str) -> str:
    return " ".join(str(text).split()) or "(no message)"


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``tetcontact`` command; returns the exit code.

    Every error is one line on stderr, ``tetcontact: error: <what> (<where>)``; ``--debug``
    (anywhere on the command line) adds the traceback.
    """
    from tetcontact.errors import TetcontactError

    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv
    argv = [a for a in argv if a != "--debug"]
    try:
        args = _build_parser().parse_args(argv)
        return int(args.func(args) or 0)
    except SystemExit as exc:  # argparse: --help, --version, usage errors (already printed)
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
    except TetcontactError as exc:
        if debug:
            traceback.print_exc()
        print(f"tetcontact: error: {_one_line(exc)}", file=sys.stderr)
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
