"""The README's Python example runs as written (so it cannot rot)."""

import os
import re

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def test_readme_python_block_runs():
    text = open(os.path.join(ROOT, "README.md"), encoding="utf-8").read()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert blocks, "the README has a Python example"
    env: dict = {}
    exec(compile(blocks[0], "README.md", "exec"), env)
    assert env["ws"].table.shape[1] == 16 and env["s"].matrix.shape == (6, 60)
