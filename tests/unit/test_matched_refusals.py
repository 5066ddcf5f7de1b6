"""Refusals of the matched/linear/canonical structure tests, via the API and the CLI."""
import subprocess
import sys
from pathlib import Path

import pytest

from lyapgen.design import design
from lyapgen.errors import DesignError, PlantError
from lyapgen.plant import plant_from_text

ROOT = Path(__file__).resolve().parents[2]

UNMATCHED = """
name: unmatched
states: [x1, x2]
inputs: [u]
parameters:
  theta: {unknown: true}
dynamics:
  x1: x2 + theta*x1**2
  x2: u
design:
  method: lyapunov_redesign
  uncertainty: adaptive
"""

NOT_CANONICAL = """
name: notcanon
states: [x1, x2]
inputs: [u]
parameters:
  a: {unknown: true}
dynamics:
  x1: x2 + x1
  x2: -a*x1 + u
design:
  method: mrac
  reference_model: {poles: [-1, -2]}
"""

Q_NOT_PD = """
name: qnotpd
states: [x1, x2]
inputs: [u]
parameters:
  a: {unknown: true}
dynamics:
  x1: x2
  x2: -a*x1 + u
design:
  method: mrac
  reference_model: {poles: [-1, -2]}
  Q: [[1, 0], [0, 0]]
"""

UNSTABILISABLE = """
name: unstab
states: [x1, x2]
inputs: [u]
dynamics:
  x1: x1 + x1**3
  x2: u
design:
  method: sontag
"""

UNSTAB_REDESIGN = """
name: unstab2
states: [x1, x2]
inputs: [u]
dynamics:
  x1: x1
  x2: -x2 + u
design:
  method: lyapunov_redesign
  uncertainty: {bound: 1, mode: sign}
"""

SIGN_UNKNOWN = """
name: signunk
states: [x1]
inputs: [u]
parameters:
  a: {unknown: true}
  g: {unknown: true, nominal: 1}
dynamics:
  x1: -a*x1 + g*u
design:
  method: mrac
  reference_model: {poles: [-1]}
"""

OUT_OF_BOUND = """
name: oob
states: [x1, x2]
inputs: [u]
dynamics:
  x1: x2
  x2: u
design:
  method: lyapunov_redesign
  uncertainty: {bound: 0.2, mode: saturation, epsilon: 0.1}
simulation:
  x0: [1, 0]
  t_final: 5
  disturbance: 0.5*sin(t)
"""

NOT_HURWITZ_MODEL = NOT_CANONICAL.replace("x1: x2 + x1", "x1: x2").replace(
    "{poles: [-1, -2]}", "{coefficients: [-1, 2]}")

CASES = [
    (UNMATCHED, "dynamics.x1", "not matched"),
    (NOT_CANONICAL, "dynamics.x1", "controllable canonical form"),
    (Q_NOT_PD, "design.Q", "positive definite"),
    (UNSTABILISABLE, "dynamics", "not stabilisable"),
    (UNSTAB_REDESIGN, "dynamics", "not stabilisable"),
    (SIGN_UNKNOWN, "dynamics.x1", "sign"),
    (OUT_OF_BOUND, "simulation.disturbance", "leaves the declared bound"),
    (NOT_HURWITZ_MODEL, "design.reference_model", "not Hurwitz"),
]


@pytest.mark.parametrize("text, key, reason", CASES, ids=[c[0].split()[1] for c in CASES])
def test_refused_with_reason(text, key, reason):
    with pytest.raises(PlantError) as exc:
        design(plant_from_text(text, file="plant.yaml"))
    msg = str(exc.value)
    assert key in msg and reason in msg, msg
    assert "plant.yaml" in msg


def test_unmatched_names_the_term():
    with pytest.raises(DesignError) as exc:
        design(plant_from_text(UNMATCHED))
    assert "theta*x1**2" in str(exc.value)
    assert "line" in str(exc.value)


@pytest.mark.parametrize("text", [UNMATCHED, NOT_CANONICAL, Q_NOT_PD, UNSTABILISABLE],
                         ids=["unmatched", "notcanon", "qnotpd", "unstab"])
def test_cli_exit_2_writes_nothing(tmp_path, text):
    plant = tmp_path / "plant.yaml"
    plant.write_text(text)
    out = tmp_path / "out"
    cmd = "design" if _has_codegen() else "verify"
    args = [sys.executable, "-m", "lyapgen", cmd, str(plant)]
    args += ["-o", str(out)] if cmd == "design" else ["--no-simulate"]
    res = subprocess.run(args, capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert res.returncode == 2, res.stderr
    assert "plant.yaml" in res.stderr
    assert not out.exists()


def _has_codegen() -> bool:
    try:
        from lyapgen.codegen import generate  # noqa: F401
    except ImportError:
        return False
    return True
