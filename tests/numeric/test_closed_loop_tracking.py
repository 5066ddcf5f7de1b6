"""Issue 3: a third-order tracking design, run in closed loop against the true plant.

The generated tuning-function controller of examples/chain3.yaml (unknown θ = 0.7,
estimate starting at 0) must drive the tracking error x1 − sin t to zero while V(t)
never increases (up to the integrator's tolerance)."""
from pathlib import Path

import numpy as np

from lyapgen.sim import make_setup, simulate

ROOT = Path(__file__).resolve().parents[2]


def test_third_order_tracking_error_vanishes_and_v_never_increases(example_design):
    d = example_design("chain3")
    run = simulate(make_setup(d, "numpy"))
    assert not run.failed.any()
    t, x, V = run.t, run.x[0], run.V[0]
    e = x[:, 0] - np.sin(t)
    late = t > 15
    assert np.max(np.abs(e[late])) < 1e-6
    assert np.max(np.abs(e)) > 0.1            # there was a transient to remove
    rises = np.diff(V)
    assert np.max(rises) <= 1e-7 * V[0]
    assert V[-1] < 1e-8 * V[0]
    # the estimate moved towards the true value θ = 0.7
    assert abs(run.xi[0, -1, 0] - 0.7) < 0.05
