"""Every ```python example of docs/python.md runs (in a folder holding the tests' fitted model as m.pixood, a
frame.png and conftest's short video as drive.mp4), each in a fresh interpreter, and exits 0."""
import os
import re
import shutil
import subprocess
import sys

import pytest

from conftest import ROOT, frame
from pngio import write_png

DOC = os.path.join(ROOT, "docs", "python.md")
EXAMPLES = re.findall(r"```python\n(.*?)```", open(DOC).read(), re.S)


def test_doc_has_examples():
    assert len(EXAMPLES) >= 5


@pytest.mark.parametrize("index", range(len(EXAMPLES)))
def test_doc_example_runs(index, model, drive, tmp_path):
    shutil.copy(model, tmp_path / "m.pixood")
    shutil.copy(model.parent / "bb.safetensors", tmp_path)  # the model references its backbone file
    write_png(tmp_path / "frame.png", frame(1)[0])
    shutil.copy(drive[0], tmp_path / "drive.mp4")
    r = subprocess.run([sys.executable, "-c", EXAMPLES[index]], cwd=tmp_path, capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, f"docs/python.md example {index + 1} failed:\n{EXAMPLES[index]}\n{r.stdout}\n{r.stderr}"
