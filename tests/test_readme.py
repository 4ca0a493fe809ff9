"""The README's Python quick start runs as written (with a shorter run)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

README = Path(__file__).resolve().parents[1] / "README.md"


def test_the_quick_start_runs(tmp_path, monkeypatch):
    """The block under 'Python quick start', its 40 s run shortened to 12 s (past the 10 s
    transient it prints), in a scratch directory: the tracking errors it prints are the
    paper's (2 cm and 1 mm after the transient)."""
    code = re.search(r"## Python quick start\n\n```python\n(.*?)```", README.read_text(),
                     re.S).group(1)
    assert "duration=40.0" in code
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    exec(compile(code.replace("duration=40.0", "duration=12.0"), str(README), "exec"),
         namespace)
    late = np.abs(namespace["res"].error[namespace["res"].t >= 10]).max(axis=0)
    assert late[:3].max() < 0.02 and late[3:].max() < 0.001
    assert (tmp_path / "runs" / "mine" / "results.npz").is_file()
    assert namespace["stack"].dim == 8
