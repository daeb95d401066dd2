"""The README's "Write your own block" example runs as written."""

from __future__ import annotations

import re
import sys
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def _python_blocks(section: str) -> list[str]:
    text = README.read_text()
    start = text.index(section)
    end = text.index("\n## ", start)
    return re.findall(r"```python\n(.*?)```", text[start:end], flags=re.S)


def test_write_your_own_block_example(tmp_path, monkeypatch):
    module, usage = _python_blocks("### Write your own block")
    assert module.startswith("# myblocks.py")
    (tmp_path / "myblocks.py").write_text(module)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "myblocks", raising=False)
    exec(compile(usage, "README.md", "exec"), {"__name__": "readme_example"})  # noqa: S102
