"""Every `python -m ...` command in the README exists, and every option it passes is one the
command's --help lists (run in-process through runpy, so the imports are shared)."""

from __future__ import annotations

import contextlib
import io
import re
import runpy
import sys
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"


def readme_commands() -> list[tuple[str, list[str]]]:
    """(module, options) of each `python -m module ...` line in the README's code blocks
    (continuation lines joined)."""
    blocks = re.findall(r"```bash\n(.*?)```", README.read_text(), flags=re.S)
    out = []
    for block in blocks:
        for line in block.replace("\\\n", " ").splitlines():
            for m in re.finditer(r"python -m ([\w.]+)([^&#]*)", line):
                out.append((m.group(1), re.findall(r"(--[\w-]+)", m.group(2))))
    return out


def help_text(module: str) -> str:
    buf = io.StringIO()
    argv = sys.argv
    sys.argv = [module, "--help"]
    try:
        with contextlib.redirect_stdout(buf), pytest.raises(SystemExit) as e:
            runpy.run_module(module, run_name="__main__", alter_sys=False)
    finally:
        sys.argv = argv
    assert e.value.code in (0, None), f"{module} --help exited with {e.value.code}"
    return buf.getvalue()


def test_the_readme_has_commands():
    mods = {m for m, _ in readme_commands()}
    assert {"experiments.pointnav", "experiments.layout_tables", "pytest"} <= mods


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # runpy on an imported submodule
@pytest.mark.parametrize("module,options", [c for c in readme_commands() if c[0] != "pytest"],
                         ids=lambda v: v if isinstance(v, str) else " ".join(v))
def test_readme_command_and_its_options_exist(module, options):
    text = help_text(module)
    missing = [o for o in options if o not in text]
    assert not missing, f"README passes {missing} to {module}, whose --help does not list them"
