"""The nominal run's 1-D right-hand side is the batch right-hand side, row for row, with the
NumPy and the C controller; the stepping loop reproduces solve_ivp and keeps its steps."""
from pathlib import Path

import numpy as np
import pytest

from lyapgen.design import design
from lyapgen.plant import load_plant
from lyapgen.sim.core import ClosedLoop, make_setup
from lyapgen.sim.integrate import solve_single

EX = Path(__file__).resolve().parents[2] / "examples"


@pytest.mark.parametrize("example", ["chain3", "lqr_double_integrator", "mrac_second_order"])
@pytest.mark.parametrize("controller", ["numpy", "c"])
def test_single_rhs_equals_batch_rhs(example, controller):
    setup = make_setup(design(load_plant(EX / f"{example}.yaml")), controller)
    loop = ClosedLoop(setup, setup.theta[None])
    f1 = loop.single(0)
    rng = np.random.default_rng(3)
    for _ in range(5):
        t = float(rng.uniform(0, setup.t_final))
        y = np.concatenate([setup.x0, setup.xi0]) + rng.normal(0, 0.3, setup.n + setup.n_xi)
        want = loop(np.array([t]), y[None, :], np.array([0]))[0]
        assert np.allclose(f1(t, y), want, rtol=1e-13, atol=1e-13)


def test_stepping_loop_reproduces_solve_ivp():
    from scipy.integrate import solve_ivp
    setup = make_setup(design(load_plant(EX / "lqr_double_integrator.yaml")), "numpy")
    loop = ClosedLoop(setup, setup.theta[None])
    y0 = np.concatenate([setup.x0, setup.xi0])
    t_eval = np.linspace(0, setup.t_final, 101)
    ours = solve_single(loop, 0.0, setup.t_final, y0, t_eval, fun1=loop.single(0),
                        rtol=1e-8, atol=1e-10)
    ref = solve_ivp(loop.single(0), (0.0, setup.t_final), y0, method="DOP853", t_eval=t_eval,
                    rtol=1e-8, atol=1e-10)
    assert not ours.failed[0]
    assert np.array_equal(ours.y[0], ref.y.T)
    steps = ours.extra["steps_t"]
    assert steps[0] == 0.0 and steps[-1] == setup.t_final and np.all(np.diff(steps) > 0)
    assert ours.extra["steps_y"].shape == (steps.size, y0.size)


def test_progress_on_stderr_for_long_runs(monkeypatch, tmp_path, capsys):
    import importlib
    import time

    from lyapgen import cli
    design_pkg = importlib.import_module("lyapgen.design")     # the package, not the function
    real = design_pkg.design

    def slow(plant):
        time.sleep(0.3)
        return real(plant)
    monkeypatch.setattr(design_pkg, "design", slow)
    monkeypatch.setattr(cli, "PROGRESS_AFTER", 0.0)
    monkeypatch.setattr(cli, "PROGRESS_EVERY", 0.1)
    out = tmp_path / "out"
    assert cli.main(["design", str(EX / "lqr_double_integrator.yaml"), "-o", str(out)]) == 0
    cap = capsys.readouterr()
    assert "lyapgen: designing lqr_double_integrator (lqr)" in cap.err
    assert "lyapgen: proving the claim" in cap.err and "s elapsed)" in cap.err
    assert "elapsed" not in cap.out
