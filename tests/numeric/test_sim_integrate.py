"""The batch integrators against ODEs with known solutions and against SciPy."""
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from lyapgen.sim.integrate import dopri45, rk4_fixed, solve_single

RATES = np.array([0.3, 1.0, 4.0, 40.0])


def decay_and_oscillator(t, Y, members):
    """y1' = -a_i y1 (a per member), (y2, y3) a unit harmonic oscillator."""
    return np.stack([-RATES[members] * Y[:, 0], Y[:, 2], -Y[:, 1]], axis=1)


def exact(t):
    return np.stack([np.exp(-RATES[:, None] * t), np.broadcast_to(np.cos(t), (len(RATES), len(t))),
                     np.broadcast_to(-np.sin(t), (len(RATES), len(t)))], axis=-1)


Y0 = np.tile([1.0, 1.0, 0.0], (len(RATES), 1))
T_EVAL = np.linspace(0, 10, 201)


def test_dopri45_matches_exact_solutions():
    fine = np.linspace(0, 10, 1001)
    sol = dopri45(decay_and_oscillator, 0, 10, Y0, fine, rtol=1e-9, atol=1e-12)
    assert sol.ok and not any(sol.message)
    # most samples fall between steps: the dense output is as accurate as the steps
    assert sol.steps.max() < len(fine) / 2
    assert np.max(np.abs(sol.y - exact(fine))) < 1e-7


def test_dopri45_error_control_is_per_member():
    """A fast-decaying member takes more steps without slowing the others down:
    each member takes exactly the steps it takes alone."""
    batch = dopri45(decay_and_oscillator, 0, 10, Y0, T_EVAL, rtol=1e-8, atol=1e-10)
    alone = []
    for i in range(len(RATES)):
        f = (lambda k: lambda t, Y, m: decay_and_oscillator(t, Y, m + k))(i)
        alone.append(dopri45(f, 0, 10, Y0[i:i + 1], T_EVAL, rtol=1e-8, atol=1e-10))
    assert list(batch.steps) == [int(s.steps[0]) for s in alone]
    assert len(set(batch.steps)) > 1
    for i, s in enumerate(alone):
        np.testing.assert_allclose(batch.y[i], s.y[0], rtol=0, atol=1e-14)


def test_dopri45_reproduces_scipy_rk45_step_for_step():
    i = 2
    f1 = lambda t, y: decay_and_oscillator(np.array([t]), y[None], np.array([i]))[0]  # noqa: E731
    ref = solve_ivp(f1, (0, 10), Y0[i], method="RK45", rtol=1e-8, atol=1e-10)
    mine = dopri45(lambda t, Y, m: decay_and_oscillator(t, Y, m + i), 0, 10, Y0[i:i + 1],
                   ref.t, rtol=1e-8, atol=1e-10)
    assert int(mine.steps[0]) == len(ref.t) - 1
    np.testing.assert_allclose(mine.y[0], ref.y.T, rtol=0, atol=1e-12)


def test_dopri45_reports_a_blow_up_and_finishes_the_rest():
    # y' = y², y(0) = c escapes at t = 1/c: member 0 escapes at t = 1, member 1 never (before 2)
    sol = dopri45(lambda t, Y, m: Y ** 2, 0, 2, np.array([[1.0], [0.1]]), np.linspace(0, 2, 21))
    assert list(sol.failed) == [True, False]
    assert "step size" in sol.message[0] and sol.message[1] == ""
    assert np.isnan(sol.y[0, -1, 0])
    np.testing.assert_allclose(sol.y[1, :, 0], 0.1 / (1 - 0.1 * sol.t), rtol=1e-6)


def test_dopri45_fails_members_whose_rhs_is_not_finite():
    def f(t, Y, m):
        out = -Y.copy()
        out[m == 1] = np.nan
        return out
    sol = dopri45(f, 0, 1, np.ones((3, 1)), np.linspace(0, 1, 5))
    assert list(sol.failed) == [False, True, False]
    np.testing.assert_allclose(sol.y[0, :, 0], np.exp(-sol.t), rtol=1e-5)


def test_rk4_fixed_is_fourth_order_and_hits_the_grid():
    errs = []
    for h in (0.025, 0.0125):          # both divide the grid spacing 0.05
        sol = rk4_fixed(decay_and_oscillator, 0, 10, Y0[:3], T_EVAL, max_step=h)
        assert sol.ok
        errs.append(np.max(np.abs(sol.y - exact(T_EVAL)[:3])))
    assert 12 < errs[0] / errs[1] < 20          # 2⁴ = 16
    with pytest.raises(ValueError):
        rk4_fixed(decay_and_oscillator, 0, 10, Y0, np.array([0.0, 1.0, 3.0]))


def test_rk4_fixed_handles_a_discontinuous_right_hand_side():
    # y' = -sign(y): reaches 0 at t = y0 and chatters there within one step
    sol = rk4_fixed(lambda t, Y, m: -np.sign(Y), 0, 2, np.array([[1.5], [0.5]]),
                    np.linspace(0, 2, 201), max_step=1e-3)
    expect = np.maximum(np.array([[1.5], [0.5]]) - sol.t, 0)
    assert np.max(np.abs(sol.y[:, :, 0] - expect)) < 2e-3


def test_solve_single_reports_failure():
    sol = solve_single(lambda t, Y, m: Y ** 2, 0, 2, np.array([1.0]), np.linspace(0, 2, 5))
    assert sol.failed[0] and "solve_ivp" in sol.message[0]
    ok = solve_single(decay_and_oscillator, 0, 10, Y0[1], T_EVAL, member=1)
    assert not ok.failed[0]
    assert np.max(np.abs(ok.y[0] - exact(T_EVAL)[1])) < 1e-8
