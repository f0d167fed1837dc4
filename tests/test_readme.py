"""The README's Python example runs as written and prints what it promises."""

import re
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_readme_python_example_runs(tmp_path):
    (block,) = re.findall(r"```python\n(.*?)```", (ROOT / "README.md").read_text(), re.S)
    assert len(block.strip().splitlines()) <= 12
    shutil.copytree(ROOT / "instances", tmp_path / "instances")
    result = subprocess.run([sys.executable, "-c", block], capture_output=True, text=True,
                            cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert "{'c2': 'O1', 'c3': 'O3'}" in result.stdout
    assert "{'c2': 'O4', 'c3': 'O2'}" in result.stdout
    assert "c2 and c3 must have the same color" in result.stdout
    assert (tmp_path / "stacking.json").exists()
