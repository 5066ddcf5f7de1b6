"""``lyapgen design`` on a bad file nominal law with two inputs (example redesign_nominal2):
exit 2, one line naming the file, the line and the key, no file written."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
GOOD = (ROOT / "examples" / "redesign_nominal2.yaml").read_text()
SECOND = "      - 0.2*sin(py) - py - vy\n"


def _line(text, fragment):
    return next(i + 1 for i, s in enumerate(text.splitlines()) if fragment in s)


@pytest.mark.parametrize("text, key, fragment, at", [
    (GOOD.replace(SECOND, ""), "design.nominal.control", "one u0_j(x) per input (2), got a "
     "list of 1", "control:"),
    (GOOD.replace(SECOND, "      - -0.2*sin(py) + py + vy\n"), "design.nominal",
     "does not make V0 decrease", "nominal:"),
    (GOOD.replace("lyapunov: 1.5*px**2", "lyapunov: -1.5*px**2"), "design.nominal.lyapunov",
     "not positive definite", "lyapunov:"),
], ids=["count", "increasing", "indefinite"])
def test_bad_nominal_exit_2(tmp_path, text, key, fragment, at):
    assert text != GOOD
    plant = tmp_path / "bad.yaml"
    plant.write_text(text)
    out = tmp_path / "out"
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    r = subprocess.run([sys.executable, "-m", "lyapgen", "design", str(plant), "-o", str(out)],
                       cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode == 2, (r.returncode, r.stderr)
    assert f"bad.yaml:{_line(text, at)}: {key} " in r.stderr, r.stderr
    assert fragment in r.stderr and "Traceback" not in r.stderr
    assert not out.exists()
