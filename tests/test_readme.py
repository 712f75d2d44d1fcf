"""The README's Python snippets run as written, as a user pastes them into `python` started at the
repository root: there the source folder `cmms_drake/` shadows any installed copy of the package.

The ```python blocks are concatenated in order and run in a fresh interpreter (``python -c``, so
that, as in an interactive session, the working directory comes first on ``sys.path``) with the
repository root as its working directory. The snippets must write nothing into the repository
(they write into a temporary or an ignored output folder): ``git status`` must show no new entries
afterwards.
"""

import pathlib
import re
import shutil
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
#: A fenced block opened by ```python (alone on its line) up to the next closing fence.
BLOCK = re.compile(r"^```python[ \t]*\n(.*?)^```[ \t]*$", re.MULTILINE | re.DOTALL)
#: Planning and simulating the paper's cases takes about a minute; leave room on a slow machine.
TIMEOUT = 600


def python_blocks(text):
    """The source of every ```python block of ``text``, in order."""
    return BLOCK.findall(text)


def git_status():
    """``git status --porcelain`` of the repository as a set of lines (untracked files one by one),
    or None where git or the repository is unavailable."""
    if shutil.which("git") is None:
        return None
    try:
        top = subprocess.run(["git", "rev-parse", "--show-toplevel"], cwd=ROOT, capture_output=True, text=True,
                             timeout=60)
        if top.returncode != 0 or pathlib.Path(top.stdout.strip()).resolve() != ROOT:
            return None
        status = subprocess.run(["git", "status", "--porcelain", "--untracked-files=all"], cwd=ROOT,
                                capture_output=True, text=True, timeout=60)
    except (OSError, subprocess.SubprocessError):
        return None
    return set(status.stdout.splitlines()) if status.returncode == 0 else None


def test_the_readme_has_python_blocks():
    assert python_blocks(README.read_text(encoding="utf-8")), "README.md has no ```python block"


def test_the_readme_snippets_run_from_the_repository_root():
    blocks = python_blocks(README.read_text(encoding="utf-8"))
    assert blocks, "README.md has no ```python block"
    code = "\n".join(blocks)
    before = git_status()
    run = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=TIMEOUT)
    assert run.returncode == 0, (
        f"the README's python blocks failed (exit {run.returncode}) run from {ROOT}:\n{run.stderr}")
    after = git_status()
    if before is not None and after is not None:
        new = sorted(after - before)
        assert not new, ("the README's python blocks wrote into the repository (write into a temporary or "
                         "an ignored output folder instead):\n" + "\n".join(new))
