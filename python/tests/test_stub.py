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


def test_tune_takes_exactly_the_native_tunes_options():
    # `detune.tune` spells out `tune_raw`'s keywords for editors and help(); a keyword added
    # to one and not the other, or a default that differs, fails here.
    import inspect

    import detune
    from detune import _detune

    def options(f):
        return [(p.name, p.kind, p.default) for p in inspect.signature(f).parameters.values()]

    assert options(detune.tune) == options(_detune.tune_raw)
