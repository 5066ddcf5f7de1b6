"""lyapgen.to_control: the python-control closed loop equals lyapgen.simulate."""
import sys
from pathlib import Path

import numpy as np
import pytest

import lyapgen

ct = pytest.importorskip("control")
ROOT = Path(__file__).resolve().parents[2]
TOL = dict(rtol=1e-8, atol=1e-10)     # as lyapgen.simulate's nominal run


def _closed_loop(d, run):
    plant, ctrl = lyapgen.to_control(d)
    states = plant.state_labels
    inputs = plant.input_labels
    loop = ct.interconnect([plant, ctrl], inputs=[], outputs=states + inputs)
    X0 = np.concatenate([run.x[0], run.xi[0]])
    resp = ct.input_output_response(loop, run.t, 0, X0=X0, solve_ivp_method="DOP853",
                                    solve_ivp_kwargs=TOL)
    n = len(states)
    return resp.outputs[:n].T, resp.outputs[n:].T, resp.states[n:].T


@pytest.mark.parametrize("example", ["chain3", "arm2", "arm2_motors", "arm2_pd"])
def test_python_control_loop_equals_simulate(example):
    d = lyapgen.design(ROOT / "examples" / f"{example}.yaml")
    run = lyapgen.simulate(d, samples=401)
    x, u, xi = _closed_loop(d, run)
    scale = max(1.0, float(np.abs(run.x).max()))
    assert np.abs(x - run.x).max() < 1e-5 * scale
    assert np.abs(xi - run.xi).max(initial=0.0) < \
        1e-5 * max(1.0, float(np.abs(run.xi).max(initial=0.0)))     # () for a static law
    assert np.abs(u - run.u).max() < 1e-4 * max(1.0, float(np.abs(run.u).max()))


def test_reference_as_input():
    """With reference="input" the controller reads r and its derivatives as inputs; fed the
    values the internal reference computes, it gives the same u and xi'."""
    d = lyapgen.design(ROOT / "examples" / "chain3.yaml")
    _, inside = lyapgen.to_control(d)
    _, outside = lyapgen.to_control(d, reference="input")
    assert outside.input_labels == ["x1", "x2", "x3", "yr", "yr_d1", "yr_d2", "yr_d3"]
    x, xi = np.array([0.3, -0.2, 0.1]), np.array([0.4])
    for t in (0.0, 1.3, 7.9):
        r = [np.sin(t), np.cos(t), -np.sin(t), -np.cos(t)]
        assert outside.output(t, xi, np.r_[x, r]) == pytest.approx(inside.output(t, xi, x), 1e-13)
        assert outside.dynamics(t, xi, np.r_[x, r]) == pytest.approx(inside.dynamics(t, xi, x),
                                                                     1e-13)


def test_parameters_and_gains_are_params():
    d = lyapgen.design(ROOT / "examples" / "chain3.yaml")
    plant, ctrl = lyapgen.to_control(d)
    assert plant.params == {"theta": 0.7}
    assert ctrl.params == {"c1": 2.0, "c2": 2.0, "c3": 2.0, "gamma": 1.0}
    x = np.array([0.3, -0.2, 0.1])
    f1 = plant.dynamics(0.0, x, [0.5])
    f2 = plant.dynamics(0.0, x, [0.5], params={"theta": 0.0})
    assert f1[0] == pytest.approx(-0.2 + 0.7 * 0.09) and f2[0] == pytest.approx(-0.2)
    u1 = ctrl.output(0.0, [0.0], x)
    u2 = ctrl.output(0.0, [0.0], x, params={"c1": 5.0})
    assert u1.shape == (1,) and not np.allclose(u1, u2)


def test_missing_python_control_is_a_clear_message(monkeypatch):
    monkeypatch.setitem(sys.modules, "control", None)
    d = lyapgen.design(ROOT / "examples" / "lqr_double_integrator.yaml")
    with pytest.raises(ModuleNotFoundError, match=r"pip install 'lyapgen\[control\]'"):
        lyapgen.to_control(d)
