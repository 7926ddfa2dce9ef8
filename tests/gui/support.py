"""Run one GUI scenario script in a fresh interpreter and turn its verdict into a
pytest outcome.

A scenario script exits 0 when every check passed, 1 on a failed check (the message on
stderr) and ``SKIP`` (77) when it cannot get what it needs (a display, GL 3.3), with the
reason as the last line of stderr. Where ``RAYCAST_REQUIRE_GUI=1`` (CI) a skip is a
failure, so a missing install step cannot pass unnoticed.
"""
from __future__ import annotations

import os
import subprocess
import sys

import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
SKIP = 77


def gui_required() -> bool:
    return os.environ.get("RAYCAST_REQUIRE_GUI", "") == "1"


def skip_or_fail(reason: str) -> None:
    """Skip with ``reason``, or fail where CI requires the GUI tests to run."""
    if gui_required():
        pytest.fail(f"RAYCAST_REQUIRE_GUI=1 but {reason}")
    pytest.skip(reason)


def run_scenario(script: str, *args: str, env: dict[str, str] | None = None,
                 timeout: float = 60.0) -> subprocess.CompletedProcess:
    """Run ``tests/gui/<script>`` with ``args`` in the project's interpreter; skip or
    fail on its verdict; return the finished process on success."""
    full_env = dict(os.environ)
    full_env.update(env or {})
    full_env["PYTHONPATH"] = os.pathsep.join(filter(None, [ROOT, full_env.get("PYTHONPATH")]))
    proc = subprocess.run([sys.executable, os.path.join(HERE, script), *args], cwd=ROOT,
                          env=full_env, capture_output=True, text=True, timeout=timeout)
    if proc.returncode == SKIP:
        lines = proc.stderr.strip().splitlines()
        skip_or_fail(lines[-1] if lines else f"{script}: skipped without a reason")
    assert proc.returncode == 0, (
        f"{script} {' '.join(args)} exited {proc.returncode}\n--- stdout\n{proc.stdout}\n--- stderr\n{proc.stderr}")
    return proc
