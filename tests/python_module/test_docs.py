"""Every ```python example of docs/python.md and docs/robot-logs.md runs (in a folder holding the tests' fitted model
as m.pixood, a frame.png, conftest's short video as drive.mp4 and the test log tests/fixtures/mcap/drive.mcap), each
in a fresh interpreter, and exits 0."""
import os
import re
import shutil
import subprocess
import sys

import pytest

from conftest import ROOT, frame
from pngio import write_png

DOCS = [os.path.join(ROOT, "docs", name) for name in ("python.md", "robot-logs.md")]
EXAMPLES = [(os.path.basename(d), e) for d in DOCS for e in re.findall(r"```python\n(.*?)```", open(d).read(), re.S)]


def test_doc_has_examples():
    assert sum(doc == "python.md" for doc, _ in EXAMPLES) >= 5
    assert any(doc == "robot-logs.md" for doc, _ in EXAMPLES)


@pytest.mark.parametrize("index", range(len(EXAMPLES)))
def test_doc_example_runs(index, model, drive, tmp_path):
    shutil.copy(model, tmp_path / "m.pixood")
    shutil.copy(model.parent / "bb.safetensors", tmp_path)  # the model references its backbone file
    write_png(tmp_path / "frame.png", frame(1)[0])
    shutil.copy(drive[0], tmp_path / "drive.mp4")
    shutil.copy(os.path.join(ROOT, "tests", "fixtures", "mcap", "drive.mcap"), tmp_path / "drive.mcap")
    doc, code = EXAMPLES[index]
    r = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, f"docs/{doc} example {index + 1} failed:\n{code}\n{r.stdout}\n{r.stderr}"
