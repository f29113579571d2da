"""The README's Python example runs as printed."""

from __future__ import annotations

import re

from conftest import REPO


def test_the_readme_example_runs(capsys):
    text = (REPO / "README.md").read_text()
    section = text.split("## From Python", 1)[1]
    blocks = re.findall(r"```python\n(.*?)```", section, flags=re.S)
    assert blocks, "no python block in the README's Python section"
    code = blocks[0]
    assert len(code.strip().splitlines()) <= 12
    exec(compile(code, "README.md", "exec"), {})
    assert "best of 256: J " in capsys.readouterr().out
