"""Mechanical and integral plants the designs refuse: exit 2, naming file, key, line, reason."""
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

ARM = """name: bad_arm
coordinates: [q1, q2]
inputs: [tau1, tau2]
parameters:
  m1: {unknown: true, nominal: 1.0, sign: positive}
  m2: {unknown: true, nominal: 1.0, sign: positive}
  k: {unknown: true, nominal: 1.0, sign: positive}
kinetic_energy: (m1 + m2)/2*q1_dot**2 + m2/2*q2_dot**2 + m2*cos(q2)*q1_dot*q2_dot
potential_energy: m1*9.81*sin(q1)
design:
  method: robot_adaptive
"""

INTEGRAL = """name: bad_integral
states: [x]
inputs: [u]
parameters:
  a: {unknown: true, nominal: 1, sign: positive}
dynamics:
  x: u/(a + x**2)
design:
  method: integral_adaptive
  weighting: 1 + x
"""

CASES = {
    "not_quadratic": (ARM.replace("m2/2*q2_dot**2", "m2/2*q2_dot**2 + m1*q1_dot"),
                      "kinetic_energy (line 8)", "degree 1 in the velocities"),
    "not_polynomial": (ARM.replace("m2/2*q2_dot**2", "m2/2*cos(q2_dot)"),
                       "kinetic_energy (line 8)", "not polynomial in the velocities"),
    "not_pd_nominal": (ARM.replace("+ m2*cos(q2)*q1_dot*q2_dot", "+ 2*m2*cos(q2)*q1_dot*q2_dot"),
                       "kinetic_energy (line 8)", "not positive definite at the nominal "
                                                  "parameters"),
    "inertia_not_pd": (ARM.replace(
        "kinetic_energy: (m1 + m2)/2*q1_dot**2 + m2/2*q2_dot**2 + m2*cos(q2)*q1_dot*q2_dot",
        "inertia_matrix:\n  - [m1, 2*m1]\n  - [2*m1, m2]"), "inertia_matrix (line 8)",
        "leading 2x2 minor"),
    "inertia_not_symmetric": (ARM.replace(
        "kinetic_energy: (m1 + m2)/2*q1_dot**2 + m2/2*q2_dot**2 + m2*cos(q2)*q1_dot*q2_dot",
        "inertia_matrix:\n  - [m1 + m2, m2*cos(q2)]\n  - [m2, m2]"), "inertia_matrix",
        "symmetric"),
    "nonlinear_parameter": (ARM.replace("m1*9.81*sin(q1)", "m1*9.81*sin(q1) + m2*exp(k*q1)"),
                            "potential_energy (line 9)", "no regressor"),
    "pd_with_unknowns": (ARM.replace("robot_adaptive", "robot_pd"), "parameters",
                         "must be known"),
    "adaptive_without_unknowns": (
        ARM.replace("{unknown: true, nominal: 1.0, sign: positive}", "1.0"), "parameters",
        "none is declared unknown"),
    "alpha_not_positive": (INTEGRAL, "design.weighting (line 10)", "must be positive"),
    "inertia_not_positive": (INTEGRAL.replace("nominal: 1, sign: positive", "nominal: -1")
                             .replace("weighting: 1 + x", "weighting: 1"),
                             "dynamics.x (line 7)", "must be positive"),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_refused_with_exit_2(tmp_path, name):
    text, where, reason = CASES[name]
    path = tmp_path / f"{name}.yaml"
    path.write_text(text)
    out = subprocess.run([sys.executable, "-m", "lyapgen", "verify", str(path), "--no-simulate"],
                         cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert out.returncode == 2, out.stdout + out.stderr
    assert str(path) in out.stderr
    assert where in out.stderr, out.stderr
    assert reason in out.stderr, out.stderr
