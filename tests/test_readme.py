"""README.md's Python session runs as a doctest and its embedded C loop compiles."""
import doctest
import re
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def _blocks(lang):
    return re.findall(rf"```{lang}\n(.*?)```", README, flags=re.S)


def test_readme_python_session(tmp_path, monkeypatch):
    pytest.importorskip("control")
    sessions = [b for b in _blocks("python") if ">>>" in b]
    assert sessions, "README.md has no Python session"
    (tmp_path / "examples").symlink_to(ROOT / "examples")
    monkeypatch.chdir(tmp_path)                       # the figure lands in tmp_path
    parser = doctest.DocTestParser()
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS)
    for i, text in enumerate(sessions):
        test = parser.get_doctest(text, {}, f"README.md session {i}", "README.md", 0)
        runner.run(test)
    result = runner.summarize(verbose=False)
    assert result.attempted >= 10 and result.failed == 0
    assert (tmp_path / "chain3.png").stat().st_size > 0


@pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")
def test_readme_embedded_loop_compiles(tmp_path):
    (code,) = [b for b in _blocks("c") if "_step(" in b]
    (tmp_path / "loop.c").write_text(code)
    r = subprocess.run(["gcc", "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-c",
                        "-I", str(ROOT / "generated"), str(tmp_path / "loop.c"), "-o",
                        str(tmp_path / "loop.o")], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
