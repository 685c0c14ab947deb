"""The OpenMP pool of the compiled kernels waits passively unless the user says otherwise
(tetcontact/__init__.py; docs/performance.md, "Threads, second round")."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest


def _policy(env_value: str | None) -> str:
    env = {k: v for k, v in os.environ.items() if k != "OMP_WAIT_POLICY"}
    if env_value is not None:
        env["OMP_WAIT_POLICY"] = env_value
    env["PYTHONPATH"] = os.pathsep.join(p for p in sys.path if p)
    code = "import os, tetcontact; print(os.environ['OMP_WAIT_POLICY'])"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                         text=True, check=True)
    return out.stdout.strip()


@pytest.mark.parametrize(("given", "expected"), [(None, "PASSIVE"), ("ACTIVE", "ACTIVE"),
                                                 ("passive", "passive")])
def test_passive_by_default_and_the_users_choice_kept(given, expected):
    assert _policy(given) == expected
