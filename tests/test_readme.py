"""README.md: its Python example runs as written and prints what it promises."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_readme_python_example_runs(tmp_path, monkeypatch, capsys):
    (block,) = re.findall(r"```python\n(.*?)```", (ROOT / "README.md").read_text(), re.S)
    assert len(block.strip().splitlines()) <= 12
    (tmp_path / "instances").symlink_to(ROOT / "instances")  # the paths it uses, from a fresh folder
    monkeypatch.chdir(tmp_path)
    exec(compile(block, "README.md", "exec"), {"__name__": "__main__"})
    out = capsys.readouterr().out
    assert "{'c2': 'O1', 'c3': 'O3'}" in out
    assert "{'c2': 'O4', 'c3': 'O2'}" in out
    assert "c2 and c3 must have the same color" in out
    assert (tmp_path / "stacking.json").exists()
