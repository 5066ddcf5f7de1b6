"""LQR, Sontag and redesign with LQR's CLF: the claim is proven for the emitted (rounded) numbers.

Full (non-diagonal) random Q and R and multi-input B: the Riccati solution is rounded to
floats, and the claim V' = −xᵀMx, M = −(P A_cl + A_clᵀ P) ≻ 0, is stated and proven for the
rationals those floats denote, so rounding can never refuse a correct design.
"""
import numpy as np
import pytest
import sympy as sp

from lyapgen.design import design
from lyapgen.design.lyap import exact_matrix, is_positive_definite
from lyapgen.plant import plant_from_text
from lyapgen.verify import verify


def _rows(M):
    return "[" + ", ".join("[" + ", ".join(f"{v:.3f}" for v in r) + "]" for r in M) + "]"


def _spd(rng, n):
    L = rng.uniform(-1, 1, (n, n))
    return np.round(L @ L.T + 0.5 * np.eye(n), 3)


def _random_lqr(seed, n=4, m=2):
    rng = np.random.default_rng(seed)
    A = np.round(rng.uniform(-1.5, 1.5, (n, n)), 2)
    B = np.round(rng.uniform(-1, 1, (n, m)), 2)
    Q, R = _spd(rng, n), _spd(rng, m)
    xs = [f"x{i + 1}" for i in range(n)]
    us = [f"u{j + 1}" for j in range(m)]
    dyn = "\n".join(f"  {xs[i]}: " + " + ".join([f"({A[i, k]})*{xs[k]}" for k in range(n)] +
                                                [f"({B[i, j]})*{us[j]}" for j in range(m)])
                    for i in range(n))
    text = f"""name: lqr_random
states: [{', '.join(xs)}]
inputs: [{', '.join(us)}]
dynamics:
{dyn}
design:
  method: lqr
  Q: {_rows(Q)}
  R: {_rows(R)}
"""
    return plant_from_text(text), A, B, Q, R


@pytest.mark.parametrize("seed", range(6))
def test_lqr_random_full_weights_multi_input(seed):
    plant, A, B, Q, R = _random_lqr(seed)
    d = design(plant)
    report = verify(d)
    assert report.passed, report.lines()
    n, m = B.shape
    K = np.array([float(v) for v in d.quantities["K"]]).reshape(m, n)
    from scipy.linalg import solve_continuous_are
    P = solve_continuous_are(A, B, Q, R)
    assert np.allclose(K, np.linalg.solve(R, B.T @ P), rtol=1e-10, atol=1e-10)
    # the certificate is for the emitted numbers, exactly
    Pe = exact_matrix(sp.Matrix(n, n, d.quantities["P"]))
    Ke = exact_matrix(sp.Matrix(m, n, d.quantities["K"]))
    Acl = sp.Matrix(A.tolist()).applyfunc(lambda v: sp.Rational(repr(float(v)))) - \
        sp.Matrix(B.tolist()).applyfunc(lambda v: sp.Rational(repr(float(v)))) * Ke
    M = sp.Matrix(n, n, d.quantities["M"])
    assert M == -(Pe * Acl + Acl.T * Pe)
    assert is_positive_definite(M) and is_positive_definite(Pe)


PENDULUM = """name: pendulum
states: [th, om]
inputs: [u]
parameters: {{g: 9.81, l: 0.7, m: 1.3, b: 0.15}}
dynamics:
  th: om
  om: (g/l)*sin(th) - b*om/(m*l**2) + u/(m*l**2)
design:
  method: {method}
  Q: {Q}
  R: {R}
{extra}"""
REDESIGN = "  uncertainty: {bound: '0.5', mode: saturation, epsilon: 0.05}\n"


@pytest.mark.parametrize("method", ["sontag", "lyapunov_redesign"])
@pytest.mark.parametrize("seed", [0, 1])
def test_default_clf_from_lqr_full_q(method, seed):
    """The inverted pendulum with V = xᵀPx from LQR: L_fV, L_gV (and the redesign's terms)
    are formed from the rationals the emitted P denotes, so the exact proof holds."""
    rng = np.random.default_rng(seed)
    Q = _spd(rng, 2).tolist()
    R = round(float(rng.uniform(0.2, 2)), 3)
    extra = REDESIGN if method == "lyapunov_redesign" else ""
    d = design(plant_from_text(PENDULUM.format(method=method, Q=Q, R=R, extra=extra)))
    report = verify(d)
    assert report.passed, report.lines()
