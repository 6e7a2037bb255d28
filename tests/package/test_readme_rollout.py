"""The README's vddo.rollout example prints what the README says it prints."""

import contextlib
import io
import re
from pathlib import Path

README = Path(__file__).resolve().parents[2] / "README.md"


def test_the_rollout_example_prints_its_literal_output():
    text = README.read_text()
    section = text[text.index("### Many runs at once: `vddo.rollout`") :]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    said = re.search(r"prints `([^`]*)`", section).group(1)
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(code, "README.md", "exec"), {})
    assert out.getvalue().strip() == said
