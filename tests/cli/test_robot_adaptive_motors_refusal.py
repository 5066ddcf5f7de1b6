"""robot_adaptive with ``actuators`` stays refused, at ``actuators`` (exit 2, nothing
written), when an unknown parameter enters the inertia matrix D; a gravity-only unknown
designs."""
from pathlib import Path

import pytest

from lyapgen import cli

ROOT = Path(__file__).resolve().parents[2]
ARM2 = (ROOT / "examples" / "arm2_adaptive_motors.yaml").read_text()
PAYLOAD = (ROOT / "examples" / "arm1_payload.yaml").read_text()
# arm1_payload (the payload mp enters J + mp l²) driven by a motor
PAYLOAD_MOTOR = PAYLOAD.replace("inputs: [tau]", "inputs: [v]").replace(
    "design:", "actuators:\n  q1: {inductance: 0.1, resistance: 1, torque_constant: 2}\ndesign:"
).replace("x0: [0.2, 0]", "x0: [0.2, 0, 0]")
CASES = {
    "two_link_a": (ARM2.replace("  a: 2.6", "  a: {unknown: true, nominal: 2}"), "a enters D"),
    "two_link_b_c": (ARM2.replace("  b: 0.8\n  c: 0.64", "  b: {unknown: true, nominal: 1}\n"
                                  "  c: {unknown: true, nominal: 1}"), "b, c enter D"),
    "one_link_payload": (PAYLOAD_MOTOR, "mp enters D"),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_unknowns_in_D_refused_at_actuators(tmp_path, capsys, name):
    text, names = CASES[name]
    path = tmp_path / f"{name}.yaml"
    path.write_text(text)
    out = tmp_path / "out"
    assert cli.main(["design", str(path), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    line = next(k + 1 for k, t in enumerate(text.splitlines()) if t.startswith("actuators:"))
    assert str(path) in err and f"actuators (line {line})" in err, err
    assert "unknown parameters enter the inertia matrix: " + names in err, err
    assert "D⁻¹" in err and "robot_tracking" in err
    assert not out.exists()
