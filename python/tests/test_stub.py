"""The type stub of the native module matches it (mypy's stubtest)."""

from __future__ import annotations

import subprocess
import sys


def test_stubtest_passes_on_the_native_module():
    done = subprocess.run(
        [sys.executable, "-m", "mypy.stubtest", "detune._detune", "--ignore-missing-stub"],
        capture_output=True, text=True, check=False,
    )
    assert done.returncode == 0, done.stdout + done.stderr
