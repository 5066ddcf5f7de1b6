"""The motor-driven 2-link arm (examples/arm2_motors.yaml) tracks its joint trajectory."""
from pathlib import Path

import numpy as np

import lyapgen
from lyapgen import cli
from tests.helpers import example_design

ROOT = Path(__file__).resolve().parents[2]


def test_lyapgen_simulate_tracks_every_joint(capsys, tmp_path):
    csv = tmp_path / "run.csv"
    assert cli.main(["simulate", str(ROOT / "examples" / "arm2_motors.yaml"),
                     "--csv", str(csv)]) == 0
    out = capsys.readouterr().out
    assert "[pass] V non-increasing" in out
    assert "[pass] finite and bounded" in out
    assert "FAIL" not in out and "[fail]" not in out
    assert csv.exists()


def test_each_coordinate_tracks_and_v_never_increases():
    run = lyapgen.simulate(example_design("arm2_motors"))
    assert run.passed
    t, x, V = run.t, run.x, run.V
    qd = np.array([0.8 * np.sin(t), 0.5 * np.cos(0.7 * t)]).T
    late = t >= 0.8 * t[-1]
    for k in range(2):                                   # every joint, separately
        assert np.max(np.abs(x[late, k] - qd[late, k])) < 1e-6
    assert abs(x[0, 0] - qd[0, 0]) > 0.2                 # it started off the trajectory
    assert np.all(np.diff(V) <= 1e-9 * max(1.0, V[0]))   # V never increases
    assert V[-1] < 1e-10 * V[0]
    # the currents settle on the torque the trajectory needs (not on 0)
    assert np.max(np.abs(x[late, 4])) > 1.0
