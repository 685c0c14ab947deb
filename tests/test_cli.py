"""The command line: exit codes and one-line errors of main(argv)."""

from __future__ import annotations

import pytest

from tetcontact.cli import main


def test_version_exits_0(capsys):
    assert main(["--version"]) == 0
    assert capsys.readouterr().out.startswith("tetcontact ")


def test_help_exits_0(capsys):
    assert main(["run", "--help"]) == 0
    assert "--resume" in capsys.readouterr().out


@pytest.mark.parametrize("argv", [[], ["frobnicate"], ["run"], ["run", "a.toml", "--bogus"]])
def test_usage_error_is_one_line_exit_2(capsys, argv):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("tetcontact: error: ") and err[-1].endswith("(command line)")
    assert "Traceback" not in "\n".join(err)


def test_debug_is_accepted_after_the_subcommand(tmp_path, capsys):
    assert main(["run", str(tmp_path / "missing.toml"), "--debug"]) == 2
    err = capsys.readouterr().err
    assert "Traceback" in err and err.strip().splitlines()[-1].startswith(
        "tetcontact: error: scenario file not found")


def test_multi_line_messages_are_joined(monkeypatch, capsys):
    import tetcontact.cli as cli
    from tetcontact.errors import InputError

    def boom(args):
        raise InputError("first\nsecond (x.toml, run)")

    monkeypatch.setattr(cli, "_cmd_run", boom)
    assert main(["run", "x.toml"]) == 2
    assert capsys.readouterr().err == "tetcontact: error: first second (x.toml, run)\n"


def test_internal_error_is_one_line_exit_1(monkeypatch, capsys):
    import tetcontact.cli as cli

    def bug(args):
        raise KeyError("oops")

    monkeypatch.setattr(cli, "_cmd_run", bug)
    assert main(["run", "x.toml"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "internal error: KeyError" in err and "--debug" in err
