"""Plant files with ``actuators:`` that are refused: exit 2, file, key and line, no file written."""
from pathlib import Path

import pytest

from lyapgen import cli

ROOT = Path(__file__).resolve().parents[2]
GOOD = (ROOT / "examples" / "arm2_motors.yaml").read_text()
Q1 = "  q1: {current: i1, inductance: 0.05, resistance: 1.2, torque_constant: 8}"
Q2 = "  q2: {current: i2, inductance: 0.05, resistance: 1.5, torque_constant: 5}"
assert Q1 in GOOD and Q2 in GOOD
LINE_Q1 = GOOD.splitlines().index(Q1) + 1


def _swap(old, new, text=GOOD):
    assert old in text
    return text.replace(old, new)


ADAPTIVE = _swap("  g1: 21.6", "  g1: {unknown: true, nominal: 20}").replace(
    "method: robot_tracking", "method: robot_adaptive").replace(
    "    Kz: [5, 5]\n", "").replace("K: [20, 10]", "K: [20, 10]\n    gamma: 1")
ADAPTIVE_D = _swap("  a: 2.6", "  a: {unknown: true, nominal: 2}", ADAPTIVE)
CASES = {
    "zero_inductance": (_swap("inductance: 0.05, resistance: 1.2",
                              "inductance: 0, resistance: 1.2"),
                        f"actuators.q1.inductance (line {LINE_Q1})", "must be positive"),
    "negative_inductance": (_swap("inductance: 0.05, resistance: 1.5",
                                  "inductance: -0.05, resistance: 1.5"),
                            f"actuators.q2.inductance (line {LINE_Q1 + 1})", "must be positive"),
    "zero_torque_constant": (_swap("torque_constant: 8", "torque_constant: 0"),
                             f"actuators.q1.torque_constant (line {LINE_Q1})",
                             "K_t must be invertible"),
    "negative_resistance": (_swap("resistance: 1.2", "resistance: -1"),
                            "actuators.q1.resistance", "cannot be negative"),
    "missing_motor": (_swap(Q2 + "\n", ""), f"actuators (line {LINE_Q1 - 1})",
                      "1 motor(s) for 2 coordinates: q2 has no motor"),
    "motor_for_unknown_coordinate": (_swap(Q2, Q2 + "\n" + Q2.replace("q2", "q3")
                                           .replace("i2", "i3")),
                                     "actuators.q3", "unknown key 'q3'"),
    "missing_constant": (_swap(", torque_constant: 8}", "}"), "actuators.q1.torque_constant",
                         "missing key"),
    "more_inputs_than_motors": (_swap("inputs: [v1, v2]", "inputs: [v1, v2, v3]"), "inputs",
                                "one voltage per motor: 2 motors (actuators), 3 inputs"),
    "current_name_clash": (_swap("current: i2", "current: i1"), "actuators.q2.current",
                           "declared twice"),
    "energy_uses_current": (_swap("potential_energy: g1*sin(q1)", "potential_energy: i1*sin(q1)"),
                            "potential_energy", "cannot depend on the motor currents"),
    "x0_without_currents": (_swap("x0: [0.3, -0.2, 0, 0, 0, 0]", "x0: [0.3, -0.2, 0, 0]"),
                            "simulation.x0", "x0 needs 6 values"),
    "tracking_with_unknowns": (_swap("  g1: 21.6", "  g1: {unknown: true, nominal: 20}"),
                               "parameters", "robot_tracking uses the model D, C, G, so every "
                                             "parameter must be known; g1 is declared unknown"),
    "adaptive_inertial": (ADAPTIVE_D, "actuators", "unknown parameters enter the inertia "
                                                   "matrix: a enters D"),
    "kz_without_actuators": (GOOD.split("actuators:")[0].replace("inputs: [v1, v2]",
                                                                 "inputs: [t1, t2]")
                             + "design:" + GOOD.split("design:")[1].replace(
                                 "x0: [0.3, -0.2, 0, 0, 0, 0]", "x0: [0.3, -0.2, 0, 0]"),
                             "design.gains.Kz", "the plant has no 'actuators'"),
    "state_plant_with_actuators": ("name: lin\nstates: [x]\ninputs: [u]\ndynamics: {x: u}\n"
                                   "actuators: {x: {inductance: 1, resistance: 1, "
                                   "torque_constant: 1}}\ndesign: {method: backstepping}\n",
                                   "actuators (line 5)", "belongs to mechanical plants"),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_refused_with_exit_2(tmp_path, capsys, name):
    text, where, reason = CASES[name]
    path = tmp_path / f"{name}.yaml"
    path.write_text(text)
    out = tmp_path / "out"
    assert cli.main(["design", str(path), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert str(path) in err
    assert where in err, err
    assert reason in err, err
    assert not out.exists()
