"""The README's Python example runs and prints what its comment says."""

import re
import subprocess
import sys
from pathlib import Path

README = Path(__file__).resolve().parent.parent / "README.md"


def test_the_python_example_of_the_readme_prints_its_comment():
    text = README.read_text()
    code = re.search(r"## In Python\n\n```python\n(.*?)```", text, re.S).group(1)
    expected = re.search(r"# (\S+ \S+): optimal\n", code).group(1)
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, check=True)
    assert result.stdout.split() == expected.split()


def test_the_readme_is_short_and_its_test_command_is_what_ci_runs():
    text = README.read_text()
    assert len(text.splitlines()) <= 150
    command = re.search(r"this is what CI runs\):\n\n```bash\n(.*?)\n```", text, re.S).group(1)
    ci = (README.parent / ".ci" / "run").read_text()
    assert command.replace("python -m pytest", "python -m pytest --durations=20") in ci
