"""verify reports what it did: passed, failed, skipped (with the reason) or assumed."""
from dataclasses import replace
from pathlib import Path

import pytest
import sympy as sp

from lyapgen.cli import main
from lyapgen.design.graph import Graph
from lyapgen.design.result import Assumption, Claim, Slack
from lyapgen.verify import (
    ASSUMPTION,
    IDENTITY,
    SLACK,
    Status,
    slack_check,
    symbolic_identity,
    verify,
)
from lyapgen.verify.sign import prove_nonpositive

EX = Path(__file__).resolve().parents[2] / "examples"
x, y, z = sp.symbols("x y z", real=True)
k = sp.Symbol("k", positive=True)


@pytest.fixture(scope="module")
def lqr(example_design):
    return example_design("lqr_double_integrator")


@pytest.fixture(scope="module")
def redesign_sign(example_design):
    return example_design("redesign_sign")


def test_skipped_proof_is_skipped_not_passed(lqr):
    check = symbolic_identity(lqr, max_ops=1)
    assert check.status is Status.SKIPPED and not check.passed and not check.failed
    assert "too large" in check.detail
    report = verify(lqr, max_ops=1)
    assert report.ok                               # a skip does not fail the report
    assert [c.status for c in report.identity_checks()] == [Status.SKIPPED, Status.PASSED]
    assert report.lines()[0].startswith("[SKIP] V' identity")
    verdict = report.verdict()
    assert "proven once" in verdict and "skipped" in verdict and "twice" not in verdict
    assert "proven twice" in verify(lqr).verdict()


def test_nothing_proven_when_every_identity_check_is_skipped(lqr):
    report = verify(lqr, max_ops=1)
    report.checks[1] = replace(report.checks[1], status=Status.SKIPPED, detail="undecided")
    assert not report.ok and not report.passed
    assert report.verdict() == "NOT proven: every V' identity check was skipped"


@pytest.mark.parametrize("term", [-z ** 2 * x ** 4, -k * (x - y) ** 2, -x ** 2 - 3 * y ** 4,
                                  -(x ** 2 + 1) / (y ** 2 + k), -x * sp.sign(x),
                                  -sp.Abs(x) * y ** 2, x * y - sp.Abs(x * y)])
def test_sign_provable_terms(term):
    res = prove_nonpositive(term)
    assert res.proven and not res.used, res.detail


@pytest.mark.parametrize("term", [
    -x ** 2 + x * y - y ** 2, -x ** 2 + 2 * x * y - y ** 2,
    -(x ** 2 + 2 * x * y + 3 * y ** 2 + 2 * y * z + z ** 2) / (1 + x ** 2)])
def test_semidefinite_quadratic_forms(term):
    res = prove_nonpositive(term)
    assert res.proven, res.detail


@pytest.mark.parametrize("term", [x ** 4, -x ** 3, x * y, -k * x + 1, x * sp.sign(x),
                                  sp.Abs(x) - x, -x ** 2 + 3 * x * y - y ** 2,
                                  -x ** 2 + 2 * x * y - y ** 2 + sp.Rational(1, 10 ** 9) * y ** 2])
def test_false_or_unprovable_signs_are_not_proven(term):
    assert not prove_nonpositive(term).proven


def test_a_provable_slack_passes(example_design):
    d = example_design("selective")
    report = verify(d)
    slack = [c for c in report.checks if c.name == SLACK]
    assert len(slack) == 1 and slack[0].status is Status.PASSED, report.lines()
    assert "1 slack term(s) ≤ 0 proven" in report.verdict()


def test_a_false_slack_fails(lqr):
    x1 = lqr.states[0]
    bad = replace(lqr, claim=Claim(lqr.claim.V_dot - x1 ** 4, "V' ≤ ...",
                                   slack=((x1 ** 4, "wrong: x1⁴ ≥ 0"),)))
    check = slack_check(bad, bad.claim.slack[0])
    assert check.status is Status.FAILED and check.failed, check.detail
    report = verify(bad)
    assert report.ok is False and report.passed is False
    assert "[FAIL] slack term ≤ 0" in "\n".join(report.lines())
    assert report.verdict().startswith("NOT proven")


def test_the_redesign_bound_is_assumed(redesign_sign):
    report = verify(redesign_sign)
    assert report.ok, report.lines()
    statuses = {c.name: c.status for c in report.checks if c.name in (SLACK, ASSUMPTION)}
    assert statuses == {SLACK: Status.ASSUMED, ASSUMPTION: Status.ASSUMED}
    assert all(c.passed for c in report.identity_checks())
    assert "|δ(x, t)| ≤ Δ(x)" in report.verdict() and "given assumptions" in report.verdict()


def test_the_redesign_slack_with_a_wrong_sign_fails(redesign_sign):
    d = redesign_sign
    (slack,) = d.claim.slack
    L, (delta, Delta) = d.quantities["LgV0"][0], slack.given[0].bound
    flipped = Slack(L * (delta + Delta * sp.sign(L)), "flipped", given=slack.given)
    assert slack_check(d, flipped).status is Status.FAILED


def test_the_bound_is_used_only_when_needed():
    delta, D = sp.symbols("delta D", real=True)
    bounded = Assumption("|δ| ≤ D", bound=(delta, D))
    res = prove_nonpositive(x * delta - sp.Abs(x) * D, given=(bounded,))
    assert res.proven and res.used == (bounded,)
    assert not prove_nonpositive(x * delta - sp.Abs(x) * D).proven
    # the worst case over |δ| ≤ D is positive: not proven even given the bound
    assert not prove_nonpositive(x * delta, given=(bounded,)).proven
    res = prove_nonpositive(-x ** 2, given=(bounded,))
    assert res.proven and res.used == ()


def test_intermediates_are_inlined_except_under_sign():
    G = Graph([x])
    L = G.define("L", 2 * x + 3 * sp.sin(x), keep=True)
    w = G.define("w", L * 2)
    eps = sp.Rational(1, 20)
    term = -w ** 2 / (sp.Abs(w) + eps) + sp.Abs(L) * 2 - eps
    res = prove_nonpositive(term, G)
    assert res.proven and "sign cases of L_" in res.detail, res.detail


def test_an_informal_assumption_is_assumed_not_passed(lqr):
    x1 = lqr.states[0]
    a = Assumption("θ̂ stays in the convex set Ω")
    d = replace(lqr, claim=Claim(lqr.claim.V_dot - x1 ** 3, "V' ≤ ...",
                                 slack=(Slack(x1 ** 3, "projection", given=(a,)),)))
    check = slack_check(d, d.claim.slack[0])
    assert check.status is Status.ASSUMED and "θ̂ stays in the convex set Ω" in check.detail
    assert d.claim.assumed == (a,)


def test_cli_prints_statuses_and_exits_0_for_assumed(capsys):
    assert main(["verify", str(EX / "redesign_sign.yaml"), "--no-simulate"]) == 0
    out = capsys.readouterr().out
    assert "[ASSUMED] slack term ≤ 0" in out and "[ASSUMED] assumption" in out
    assert "[PASS] slack" not in out


def test_identity_name_constant(lqr):
    assert {c.name for c in verify(lqr).checks} == {IDENTITY}
