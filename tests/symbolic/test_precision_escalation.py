"""The high-precision identity test decides by escalating the precision, never by rounding.

Tuning functions on x_i' = x_{i+1} + θ sin(x_i), x_n' = u + θ x_n² tracking 0.1 sin t cancel
terms 10^34 (n = 6) to 10^60 (n = 7) times larger than V' at the random points: a fixed
60-digit evaluation refused these correct laws. A flipped sign must still fail both tests.
"""
import mpmath
import pytest
import sympy as sp

from lyapgen.design import design
from lyapgen.plant import plant_from_text
from lyapgen.verify import _judge_precisions, randomized_identity, verify


def sin_chain(n: int):
    dyn = "\n".join(f"  x{i}: x{i + 1} + th*sin(x{i})" for i in range(1, n))
    text = f"""name: sin{n}
states: [{', '.join(f'x{i}' for i in range(1, n + 1))}]
inputs: [u]
parameters:
  th: {{unknown: true}}
dynamics:
{dyn}
  x{n}: u + th*x{n}**2
output: x1
design:
  method: tuning_functions
simulation:
  parameters: {{th: 0.5}}
  x0: [{', '.join(['0.1'] + ['0'] * (n - 1))}]
  t_final: 10
  reference: 0.1*sin(t)
"""
    return plant_from_text(text, f"sin{n}.yaml")


@pytest.mark.parametrize("n", [6, 7])
def test_sin_chain_tuning_functions_is_proven(n):
    report = verify(design(sin_chain(n)))
    assert report.passed, report.lines()
    rnd = report.checks[1]
    assert rnd.kind == "randomised high-precision identity test"
    assert "doubled until conclusive" in rnd.detail and "skipped" not in rnd.detail


@pytest.mark.parametrize("n", [6, 7])
def test_sin_chain_flipped_sign_fails_both_tests(n):
    d = design(sin_chain(n))
    G = d.graph
    alpha = d.quantities["alpha"][n - 2]
    terms = sp.Add.make_args(G.definition(alpha))
    G.redefine(alpha, sp.Add(*terms[1:]) - terms[0])
    report = verify(d)
    assert not report.passed
    assert [c.failed for c in report.checks[:2]] == [True, True], report.lines()
    assert "the same at" in report.checks[1].detail


def _synthetic(true_residual, condition, scale=1.0):
    """(residual, scale) of an evaluation at d digits: the true value plus rounding K·10^-d
    (with a digit-dependent sign pattern, as real rounding has)."""
    def at(d):
        with mpmath.workdps(d + 10):
            noise = mpmath.mpf(condition) * mpmath.mpf(10) ** (-d) * (1 if d % 120 else -0.7)
            return mpmath.mpf(true_residual) + noise, mpmath.mpf(scale)
    return at


def test_judge_rounding_is_zero_at_some_precision():
    # cancellation of 10^80: 60 digits see only noise, 120 digits leave 10^-40, 240 decide
    verdict, rel, digits = _judge_precisions(_synthetic(0, "1e80"))
    assert verdict == "zero" and digits == 240


def test_judge_real_residual_is_nonzero_even_under_cancellation():
    for resid in (1e-3, 1e-30):
        verdict, rel, digits = _judge_precisions(_synthetic(resid, "1e80"))
        assert verdict == "nonzero", (resid, verdict)
        assert rel == pytest.approx(resid)


def test_judge_never_decides_on_noise():
    verdict, _, digits = _judge_precisions(_synthetic(1e-3, "1e2000"))
    assert verdict == "undecided" and digits == 960


def test_undecided_is_skipped_not_passed(monkeypatch):
    import importlib
    V = importlib.import_module("lyapgen.verify")      # the module, not lyapgen.verify()
    monkeypatch.setattr(V, "_judge_precisions", lambda at: ("undecided", 1.0, 960))
    check = randomized_identity(design(sin_chain(2)), points=2)
    assert check.status is V.Status.SKIPPED and not check.failed
    assert check.detail.startswith("undecided")
