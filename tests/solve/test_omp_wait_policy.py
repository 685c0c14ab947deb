"""The OpenMP pool of the compiled kernels spins briefly (GOMP_SPINCOUNT=10000) unless the
user chose a wait policy or a spin count (tetcontact/__init__.py; docs/performance.md,
"Waiting threads")."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest


def _environment(given: dict[str, str]) -> tuple[str, str]:
    env = {k: v for k, v in os.environ.items()
           if k not in ("OMP_WAIT_POLICY", "GOMP_SPINCOUNT")}
    env.update(given)
    env["PYTHONPATH"] = os.pathsep.join(p for p in sys.path if p)
    code = ("import os, tetcontact; print(os.environ.get('OMP_WAIT_POLICY', '-'), "
            "os.environ.get('GOMP_SPINCOUNT', '-'))")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                         text=True, check=True)
    policy, spin = out.stdout.split()
    return policy, spin


@pytest.mark.parametrize(("given", "expected"), [
    ({}, ("-", "10000")),
    ({"OMP_WAIT_POLICY": "PASSIVE"}, ("PASSIVE", "-")),
    ({"OMP_WAIT_POLICY": "active"}, ("active", "-")),
    ({"GOMP_SPINCOUNT": "300000"}, ("-", "300000")),
])
def test_short_spin_by_default_and_the_users_choice_kept(given, expected):
    assert _environment(given) == expected
