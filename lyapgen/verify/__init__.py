"""Proving the design's claim about V' along the closed loop.

Two independent arguments are made for every design:

1. **Exact symbolic identity.** V' is formed by the chain rule along the true
   closed loop (plant with θ as a symbol, the control law, the update laws, the
   reference's derivatives). For strict-feedback designs the residual
   ``V' − claim − Σ slack`` is written in the z-coordinates with every partial
   derivative kept as a symbol (the design's :class:`~lyapgen.design.result.ProofPlan`)
   and expands to the zero polynomial; other designs are expanded in full.
2. **Randomised identity test.** V is evaluated with dual numbers (value,
   d/dt) at random points, with tangents seeded by the closed-loop vector field,
   which differentiates V without the design's own symbolic derivatives. For
   rational designs this is exact arithmetic modulo p = 2⁶¹ − 1 and the
   Schwartz–Zippel lemma bounds the chance that a nonzero residual passes; with
   transcendental functions it is mpmath at 60 digits, doubled (up to 960) until two
   precisions decide whether the residual is rounding or real.
"""
from __future__ import annotations

import random
import time
from dataclasses import dataclass, field
from enum import Enum

import mpmath
import sympy as sp

from .. import progress
from ..design.result import Design, Slack
from .evaluate import (
    P61,
    Degree,
    HighPrecision,
    ModP,
    NotRational,
    Singular,
    evaluate,
    is_rational_expression,
)

__all__ = ["verify", "ProofReport", "ProofCheck", "Status", "symbolic_identity",
           "randomized_identity", "slack_check", "slack_checks", "assumption_checks", "base_rates",
           "invariance_check", "exact", "IDENTITY", "SLACK", "ASSUMPTION", "INVARIANCE"]


class Status(str, Enum):
    """What a check did. Only ``FAILED`` fails a report (exit status 1)."""

    PASSED = "passed"      # checked, and it holds
    FAILED = "failed"      # checked, and it does not hold (or no argument was found)
    SKIPPED = "skipped"    # not run; ``detail`` says why
    ASSUMED = "assumed"    # rests on an assumption lyapgen cannot check; ``detail`` names it

    @property
    def mark(self) -> str:
        return {"passed": "PASS", "failed": "FAIL", "skipped": "SKIP", "assumed": "ASSUMED"}[self]


@dataclass
class ProofCheck:
    """One argument of a proof: its name, status, kind of argument and what it found."""

    name: str
    status: Status
    kind: str
    detail: str
    seconds: float = 0.0

    @property
    def passed(self) -> bool:
        return self.status is Status.PASSED

    @property
    def failed(self) -> bool:
        return self.status is Status.FAILED

    def line(self) -> str:
        return (f"[{self.status.mark}] {self.name}: {self.kind} — {self.detail} "
                f"({self.seconds:.2f} s)")


def _check(name, ok: bool, kind, detail, seconds=0.0) -> ProofCheck:
    return ProofCheck(name, Status.PASSED if ok else Status.FAILED, kind, detail, seconds)


@dataclass(repr=False)
class ProofReport:
    design: Design
    checks: list = field(default_factory=list)

    @property
    def ok(self) -> bool:
        """No check failed and the identity was proven at least once.

        Skipped and assumed checks do not fail a report, but a report whose every
        identity check was skipped proves nothing and is not ok.
        """
        if any(c.failed for c in self.checks):
            return False
        ids = self.identity_checks()
        return not ids or any(c.passed for c in ids)

    passed = ok                    # the same

    def of(self, status: Status) -> list:
        return [c for c in self.checks if c.status is status]

    def identity_checks(self) -> list:
        return [c for c in self.checks if c.name == IDENTITY]

    def verdict(self) -> str:
        """One phrase for the summary: what was proven and how (or that it failed)."""
        failed = self.of(Status.FAILED)
        if failed:
            return "NOT proven: " + ", ".join(c.name for c in failed) + " failed"
        if not self.ok:
            return "NOT proven: every V' identity check was skipped"
        ran = [c for c in self.identity_checks() if c.passed]
        skipped = [c for c in self.identity_checks() if c.status is Status.SKIPPED]
        if len(ran) >= 2:
            out = "proven twice (exact symbolic and randomised)"
        elif ran:
            out = f"proven once ({ran[0].kind})"
            if skipped:
                out += f"; {skipped[0].kind} skipped"
        else:
            out = "no V' identity checked"
        slack = [c for c in self.checks if c.name == SLACK]
        if slack:
            n_ok = sum(c.passed for c in slack)
            n_as = sum(c.status is Status.ASSUMED for c in slack)
            parts = []
            if n_ok:
                parts.append(f"{n_ok} slack term(s) ≤ 0 proven")
            if n_as:
                parts.append(f"{n_as} slack term(s) ≤ 0 given assumptions")
            out += "; " + ", ".join(parts)
        inv = [c for c in self.checks if c.name == INVARIANCE]
        if inv:
            out += f"; {len(inv)} invariant interval(s) of θ̂ proven (the projection's box)"
        assumed = [c for c in self.of(Status.ASSUMED) if c.name == ASSUMPTION]
        if assumed:
            out += "; assuming " + "; ".join(c.detail for c in assumed)
        return out

    def __repr__(self) -> str:
        head = (f"<ProofReport {self.design.plant.name}: "
                f"{self.verdict()}, claim {self.design.claim.text}")
        return "\n  ".join([head] + self.lines()) + ">"

    def lines(self) -> list:
        return [c.line() for c in self.checks]


IDENTITY = "V' identity"
SLACK = "slack term ≤ 0"
ASSUMPTION = "assumption"
INVARIANCE = "invariant set"


def base_rates(design: Design, *, proof: bool = False) -> dict:
    """Closed-loop time derivatives of the base variables (x, ξ, r).

    The control's floats are made exact (:func:`exact`) *before* it is substituted into
    the plant: SymPy distributes a rational input gain over the law's terms, and the
    product of a rational and a Float would be rounded, so that the closed loop would not
    be the one the emitted numbers give (a multi-input LQR with B ≠ 0/1 failed that way).
    """
    plan = design.proof_plan
    rates = {}
    usub = dict(zip(design.inputs, (exact(c) for c in design.control)))
    if proof and plan is not None:
        rates.update(plan.rates)
    else:
        for x, f in zip(design.states, design.plant_rhs):
            rates[x] = f.xreplace(usub)
    if proof and plan is not None:
        rates = {k: v.xreplace(usub) for k, v in rates.items()}
    rates.update(zip(design.controller_states, design.xi_dot))
    rates.update(zip(design.reference, design.reference_rates))
    return rates


def exact(expr):
    """Replace floating-point numbers by the rationals their repr prints as."""
    expr = sp.sympify(expr)
    floats = expr.atoms(sp.Float)
    return expr.xreplace({f: sp.Rational(repr(float(f))) for f in floats}) if floats else expr


def _target(design: Design) -> sp.Expr:
    return design.claim.V_dot + design.claim.slack_sum


def symbolic_identity(design: Design, *, max_ops: int = 200_000) -> ProofCheck:
    """Prove V' − claim − Σ slack ≡ 0 exactly (see module docstring)."""
    t0 = time.perf_counter()
    graph = design.graph
    plan = design.proof_plan
    subs = dict(design.claim.proof_subs)
    if plan is not None:
        # the proof's dynamics must be the plant's
        lhs = graph.inline([plan.rates[x] for x in design.states])
        rhs = list(design.plant_rhs)
        implicit_rates = {a for entry in plan.implicit for a in entry.rates}
        for a, b, x in zip(lhs, rhs, design.states):
            if a in implicit_rates:
                continue
            if sp.expand(a - b) != 0 and not _expands_to_zero(sp.numer(sp.together(a - b))):
                # (rational rates, e.g. D⁻¹ as adj D / det D: compare over one denominator)
                return _check(IDENTITY, False, "exact symbolic",
                              f"the proof plan's {x}' differs from the plant",
                              time.perf_counter() - t0)
        rates = base_rates(design, proof=True)
        R = sp.Add(*[graph.diff(design.lyapunov, v) * r for v, r in rates.items()])
        R -= _target(design)
        if plan.implicit:
            R, problem = _eliminate_implicit(design, R, subs)
            if problem:
                return _check(IDENTITY, False, "exact symbolic", problem, time.perf_counter() - t0)
        keep = set(plan.keep)
        stems = set(plan.keep_derivatives_of)

        def kept(sym):
            return sym in keep or (graph.is_derivative(sym) and graph.stem(sym) in stems)
        how = plan.description
        if _z_identity_se(design, R, subs, kept):
            return _check(IDENTITY, True, "exact symbolic", f"{how}: V' − claim ≡ 0",
                          time.perf_counter() - t0)
        # SymEngine did not reduce it to 0: SymPy decides (a wrong law, or an identity
        # that needs SymPy's simplification)
        keys = set(plan.subs)
        R = sp.expand(graph.inline([R], keep=kept)[0].xreplace(subs))
        for _ in range(2 * len(design.states) + 2):
            if not (R.free_symbols & keys):
                break
            # x_{k+1} -> z_{k+1} + y_r^(k) + α_k brings α_k back: substitute it once more
            R = sp.expand(R.xreplace(plan.subs))
            R = sp.expand(graph.inline([R], keep=kept)[0].xreplace(subs))
        if R != 0:
            # rational gains (a matrix Γ⁻¹) leave terms over a common denominator
            R = sp.expand(sp.fraction(sp.together(R))[0])
    else:
        # expand everything: V as an explicit function, differentiated by SymPy
        # every Float denotes the rational its repr prints as: convert the definitions
        # and outputs first, so that no floating-point arithmetic happens in the proof
        V, target, *rhs = _inline_exact(graph, [design.lyapunov, _target(design)] +
                                        [r for r in base_rates(design).values()])
        if sp.count_ops(V) + sum(sp.count_ops(e) for e in rhs) > max_ops:
            return ProofCheck(IDENTITY, Status.SKIPPED, "exact symbolic",
                              f"expression too large ({max_ops} operations at most); the "
                              "randomised test alone decides", time.perf_counter() - t0)
        variables = list(base_rates(design).keys())
        R = sp.Add(*[sp.diff(V, v) * r for v, r in zip(variables, rhs)]) - target
        R = exact(R.xreplace(subs))
        how = "exact symbolic identity, fully expanded"
        if R.has(sp.Piecewise) or _has_roots(R):
            R, extra = _vanishes_branchwise(R)
            how += extra
        else:
            R = sp.expand(R)
            if R != 0:
                R = sp.simplify(R)
    ok = R == 0
    detail = f"{how}: V' − claim ≡ 0" if ok else f"{how}: residual {_short(R)} ≠ 0"
    return _check(IDENTITY, ok, "exact symbolic", detail, time.perf_counter() - t0)


def _z_identity_se(design: Design, R, subs, kept) -> bool:
    """The z-coordinate residual ``R`` (SymPy, over the graph's symbols) expands to 0 in
    SymEngine: True is a proof, False means "not shown" (SymPy then decides).

    The same computation as SymPy's route, in SymEngine: substitute every intermediate not
    ``kept``, then ``proof_subs``, expand; while a rewritten variable (``plan.subs``) is
    left, rewrite it, substitute and expand again; a nonzero polynomial over a common
    denominator (rational gains) is reduced to its expanded numerator. SymEngine's
    symbols are names: the route is used only when every symbol involved has a name of
    its own, and without floating-point numbers (whose SymEngine arithmetic rounds).
    """
    import symengine as se
    graph = design.graph
    plan = design.proof_plan
    names: dict = {}
    for e in [R, *subs.keys(), *subs.values(), *plan.subs.keys(), *plan.subs.values()]:
        for x in sp.sympify(e).free_symbols:
            known = graph.symbol_named(x.name)
            if names.setdefault(x.name, x) != x or (known is not None and known != x):
                return False
    try:
        to_se = [(se.sympify(a), se.sympify(b)) for a, b in subs.items()]
        rewrite = {se.sympify(a): se.sympify(b) for a, b in plan.subs.items()}
        Rs = se.sympify(R)
    except Exception:  # pragma: no cover - an object SymEngine does not know
        return False
    subs_se = dict(to_se)
    keys = set(rewrite)

    def step(e):
        e = graph.se_inline([e], keep=kept)[0]
        if e.atoms(se.RealDouble):
            raise _Inexact()
        return se.expand(e.xreplace(subs_se) if subs_se else e)
    try:
        Rs = step(Rs)
        for _ in range(2 * len(design.states) + 2):
            if not (Rs.free_symbols & keys):
                break
            # x_{k+1} -> z_{k+1} + y_r^(k) + α_k brings α_k back: substitute it once more
            Rs = step(se.expand(Rs.xreplace(rewrite)))
    except _Inexact:
        return False
    if Rs != 0:
        # rational gains (a matrix Γ⁻¹) leave terms over a common denominator
        Rs = _se_expand_fully(Rs.as_numer_denom()[0])
    return Rs == 0


def _se_expand_fully(e, rounds: int = 4):
    """``symengine.expand`` until nothing changes (at most ``rounds`` times), then the radicals
    in normal form (:func:`_se_radicals_reduced`): one expansion can leave a product with a sum
    in it (√(τ² + m²)·√(τ² + m²) = τ² + m² formed while expanding: a projection's boundary
    layer times the law's smoothed |τ|), and SymEngine keeps X·√X and X^(3/2) apart when X is
    a sum."""
    import symengine as se
    for _ in range(rounds):
        f = se.expand(e)
        if f == e:
            break
        e = f
    if e != 0:
        e = _se_radicals_reduced(e)
    return e


def _se_radicals_reduced(e):
    """``e`` with every power X^(p/q) (p > 0, q > 1) written S^p for one new symbol S per
    expanded radicand X and q, expanded, and S^k reduced to S^(k mod q)·X^(k div q): an
    identity (S^q = X and S^p = X^(p/q) for the principal root), after which equal radicals
    in different forms cancel. ``e`` unchanged if a power has a negative fractional
    exponent."""
    import symengine as se
    roots: dict = {}
    sub = {}
    for p in e.atoms(se.Pow):
        base, k = p.args
        if k.is_integer or not k.is_Rational:
            continue
        num, den = k.get_num_den()
        if num < 0:
            return e
        key = (se.expand(base), int(den))
        S = roots.setdefault(key, se.Dummy("root"))
        sub[p] = S ** int(num)
    if not sub:
        return e
    f = se.expand(e.xreplace(sub))
    for (X, q), S in roots.items():
        powers = {a for a in f.atoms(se.Pow) if a.args[0] == S}
        red = {}
        for a in powers:
            k = int(a.args[1])
            if k >= q:
                red[a] = S ** (k % q) * X ** (k // q)
        if red:
            f = se.expand(f.xreplace(red))
    return f


class _Inexact(Exception):
    """A floating-point number in the z-coordinate residual."""


def _inline_exact(graph, exprs) -> list:
    """Like ``graph.inline(exprs)``, with every Float made exact before any substitution."""
    exprs = [exact(e) for e in exprs]
    values: dict = {}
    for s, e in graph.assignments(exprs):
        values[s] = exact(e).xreplace(values)
    return [e.xreplace(values) for e in exprs]


def _has_roots(e) -> bool:
    return any(p.exp.is_Rational and not p.exp.is_Integer and p.exp.q == 2
               for p in sp.sympify(e).atoms(sp.Pow))


def _vanishes_branchwise(R):
    """Prove R ≡ 0 on every feasible branch of its Piecewise parts.

    Each Piecewise (ordered: branch k holds where cond_k is true and every
    earlier condition false) is replaced by one branch at a time; combinations
    whose conditions contradict each other (SymPy reduces their conjunction to
    False) are skipped. Each remaining branch residual must vanish as an
    algebraic identity (:func:`_vanishes`). Returns (0 or the first nonzero
    residual, a note for the report).
    """
    branches = [(sp.true, R)]
    done = []
    count = 0
    while branches:
        cond, e = branches.pop()
        pieces = sorted(e.atoms(sp.Piecewise), key=sp.default_sort_key)
        if not pieces:
            count += 1
            if not _vanishes(e):
                return e, f" (branch where {cond})"
            done.append(cond)
            continue
        pw = pieces[0]
        earlier = []
        for expr_k, c_k in pw.args:
            c = sp.And(cond, c_k, *[sp.Not(ce) for ce in earlier])
            earlier.append(c_k)
            if c == sp.false:
                continue
            branches.append((c, e.xreplace({pw: expr_k})))
            if c_k == sp.true:
                break
        if count > 256:  # pragma: no cover - absurd branching
            return e, " (too many Piecewise branches)"
    note = ""
    if count > 1:
        note = f"; {count} Piecewise branches, each an identity"
    if _has_roots(R):
        note += "; square roots s = √E reduced with s² = E"
    return sp.Integer(0), note


def _vanishes(e) -> bool:
    """e ≡ 0 as an algebraic function: expand; else clear denominators and reduce
    every square root s = √E of the numerator with s² = E (exact, no numerics)."""
    e = sp.expand(e)
    if e == 0:
        return True
    num = sp.expand(sp.numer(sp.together(e)))
    if num == 0:
        return True
    roots = {}
    for p in num.atoms(sp.Pow):
        if p.exp.is_Rational and p.exp.q == 2:
            roots.setdefault(p.base, sp.Dummy("s"))
    if not roots:
        return sp.simplify(num) == 0
    rep = {}
    for p in num.atoms(sp.Pow):
        if p.base in roots and p.exp.is_Rational and p.exp.q == 2:
            rep[p] = roots[p.base] ** int(p.exp * 2)
    num = sp.expand(num.xreplace(rep))
    try:
        for base, s in sorted(roots.items(), key=lambda kv: sp.default_sort_key(kv[0])):
            num = sp.expand(sp.rem(num, s ** 2 - base, s)) if num.has(s) else num
    except (sp.PolynomialError, sp.GeneratorsNeeded):
        num = sp.expand(num.xreplace({s: sp.sqrt(b) for b, s in roots.items()}))
    if num == 0:
        return True
    return sp.expand(sp.simplify(num)) == 0


def _expands_to_zero(e) -> bool:
    """e expands to the zero polynomial (SymEngine's expansion, SymPy's as a fallback)."""
    try:
        import symengine as se
        return se.expand(se.sympify(e)) == 0
    except Exception:  # pragma: no cover - a function SymEngine lacks
        return sp.expand(e) == 0


def _eliminate_implicit(design: Design, R, subs):
    """Use the plan's implicit rates M a = b: see :class:`~lyapgen.design.result.ProofPlan`.

    Returns (R with (∂R/∂a)·a replaced by lamᵀb, None) or (None, reason).
    """
    graph = design.graph
    plan = design.proof_plan
    usub = dict(zip(design.inputs, design.control))
    rate_of = {r: x for x, r in plan.rates.items()}
    for entry in plan.implicit:
        avars, M, b, lam = entry.rates, entry.matrix, entry.rhs, entry.multiplier
        M = sp.Matrix(M)
        # the plant's rates solve M a = b
        f = sp.Matrix([design.plant_rhs[design.states.index(rate_of[a])] for a in avars])
        for i, res in enumerate(graph.inline(list(M * f - sp.Matrix(b)))):
            if not _expands_to_zero(sp.numer(sp.together(res))):
                return None, f"the plant's rate of {rate_of[avars[i]]} does not solve row " \
                             f"{i + 1} of " \
                             "the proof plan's implicit equations"
        coeff = [sp.diff(R, a) for a in avars]
        if any(c.has(*avars) for c in coeff):
            return None, "V' is not affine in the implicitly given rates"
        lam = sp.Matrix(lam)
        for i, (c, m) in enumerate(zip(coeff, M.T * lam)):
            d = sp.expand(graph.inline([c - m])[0].xreplace(subs))
            if d != 0:
                return None, f"∂V'/∂{avars[i]} is not (Mᵀλ)_{i + 1}: residual {_short(d)}"
        R = R.xreplace({a: 0 for a in avars}) + \
            sp.Add(*[li * sp.sympify(bi).xreplace(usub) for li, bi in zip(lam, b)])
    return R, None


def _short(e, n=160):
    s = str(e)
    return s if len(s) <= n else s[:n] + "..."


def randomized_identity(design: Design, *, points: int = 4, seed: int = 0) -> ProofCheck:
    """Dual-number evaluation of V' − claim at random points (exact mod p when rational).

    With transcendental functions each point is evaluated in mpmath at 60, 120, 240, ...
    digits until the residual is conclusive (:func:`_judge_precisions`): a correct law's
    residual is rounding and shrinks by 10^-d when the precision doubles from d digits, a
    wrong law's residual is a fixed number that two precisions reproduce.
    """
    with mpmath.workdps(mpmath.mp.dps):      # every evaluation sets its own precision
        return _randomized_identity(design, points=points, seed=seed)


# Precisions (significant digits) of the high-precision test: start, and the last one tried.
HP_DIGITS = 60
HP_MAX_DIGITS = 960
# |residual| / max(|V'|, |claim|, 1) at or below this is zero; the bound on the rounding
# error of the last evaluation is added to the residual before comparing.
HP_ZERO = 1e-45
# two precisions that agree on the residual to this relative difference reproduce it
HP_AGREE = 1e-6


def _judge_precisions(residual_at, digits=HP_DIGITS, max_digits=HP_MAX_DIGITS):
    """Decide whether the residual of one point is zero, escalating the precision.

    ``residual_at(d)`` evaluates (residual, scale) with d significant digits. Rounding in
    an evaluation at d digits is ε_d ≈ K·10^-d, where the condition K (the size of the
    terms that cancel, relative to the result) does not depend on d; so from the residuals
    r_d and r_2d of two precisions the rounding of the finer one is estimated as
    |r_d − r_2d|·10^-d. The point is

    * **zero** when |r_2d| plus that estimate is at most ``HP_ZERO``·scale;
    * **nonzero** when r_d and r_2d agree to ``HP_AGREE`` (relative) and exceed the zero
      level: rounding at d digits is then far below the residual, which is real;
    * otherwise undecided at these precisions: the precision doubles, up to ``max_digits``.

    Returns (verdict, relative residual, digits used), verdict one of "zero", "nonzero",
    "undecided".
    """
    prev, scale = residual_at(digits)
    if abs(prev) <= HP_ZERO * scale:
        return "zero", float(abs(prev) / scale), digits
    d = digits
    while 2 * d <= max_digits:
        cur, scale = residual_at(2 * d)
        rounding = abs(prev - cur) * mpmath.mpf(10) ** (-d)
        rel = float(abs(cur) / scale)
        if abs(cur) + rounding <= HP_ZERO * scale:
            return "zero", rel, 2 * d
        if abs(prev - cur) <= HP_AGREE * abs(cur):
            return "nonzero", rel, 2 * d
        prev, d = cur, 2 * d
    return "undecided", float(abs(prev) / scale), d


def _randomized_mod_p_se(design: Design, *, points: int, seed: int, t0: float):
    """The randomised test of a rational design on the graph's SymEngine definitions
    (:mod:`.program`); None when it does not apply (a function, a root, an approximate
    intermediate, two symbols of one name), and the SymPy evaluation runs instead.

    The same test as :func:`_randomized_identity`'s modulo p: values of every intermediate,
    V, the claim and the rates at a random point; tangents of V seeded by the rates.
    """
    import symengine as se

    from .program import Program, degrees, tangents_mod_p, values_mod_p
    graph = design.graph
    if design.proof_plan is not None and design.proof_plan.exact:
        return None
    rates = base_rates(design)
    subs = dict(design.claim.proof_subs)
    target = _target(design).xreplace(subs)
    outputs = [design.lyapunov, target] + list(rates.values())
    names: dict = {}
    for e in outputs + list(rates) + list(subs) + list(subs.values()):
        for x in sp.sympify(e).free_symbols:
            known = graph.symbol_named(x.name)
            if names.setdefault(x.name, x) != x or (known is not None and known != x):
                return None
    try:
        out_se = [se.sympify(e) for e in outputs]
        prog = Program()
        for s, e in graph.se_assignments(out_se):
            prog.bind(s, e)
        roots = [prog.add(e) for e in out_se]
    except NotRational:
        return None
    except Exception:  # pragma: no cover - an object SymEngine does not know
        return None
    iV, itarget, irates = roots[0], roots[1], dict(zip((v.name for v in rates), roots[2:]))
    order = prog.reach([iV])
    base = sorted(prog.symbols)
    alias = [(a.name, b.name) for a, b in subs.items()]
    rng = random.Random(seed)
    done = tried = 0
    while done < points and tried < 20 * points:
        tried += 1
        point = {s: rng.randrange(1, P61) for s in base}
        for a, b in alias:
            point[a] = point[b]
        try:
            val = values_mod_p(prog, point)
        except Singular:
            continue
        seed_t = {v: val[i] for v, i in irates.items()}
        Vd = tangents_mod_p(prog, order, val, seed_t)[iV]
        if (Vd - val[itarget]) % P61 != 0:
            return _check(IDENTITY, False, "randomised exact identity test",
                          f"residual nonzero modulo 2^61-1 at point {done + 1}",
                          time.perf_counter() - t0)
        done += 1
    if done < points:
        return _check(IDENTITY, False, "randomised identity test",
                      f"only {done} of {points} random points were regular",
                      time.perf_counter() - t0)
    from .evaluate import _dadd
    deg, tan = degrees(prog, order, irates)
    deg = int(max(_dadd(tan[iV], deg[itarget])[0], 1))
    return _passed_mod_p(points, deg, t0)


def _passed_mod_p(points, deg, t0) -> ProofCheck:
    bound = f"{deg}/(2^61-1))^{points} ≈ {(deg / P61) ** points:.1e}"
    return _check(IDENTITY, True, "randomised exact identity test",
                  f"{points} points modulo 2^61-1, dual-number V'; residual numerator degree "
                  f"≤ {deg}, error probability ≤ ({bound}", time.perf_counter() - t0)


def _randomized_identity(design: Design, *, points: int, seed: int) -> ProofCheck:
    t0 = time.perf_counter()
    fast = _randomized_mod_p_se(design, points=points, seed=seed, t0=t0)
    if fast is not None:
        return fast
    graph = design.graph
    rates = base_rates(design)
    target = _target(design).xreplace(dict(design.claim.proof_subs))
    outputs = [design.lyapunov, target] + list(rates.values())
    # intermediates the design emits approximately (quadrature) are evaluated exactly
    exact_defs = dict(design.proof_plan.exact) if design.proof_plan is not None else {}
    assigns = [(s, exact_defs.get(s, e)) for s, e in graph.assignments(outputs)]
    needed = [(s, exact_defs.get(s, e)) for s, e in graph.assignments([design.lyapunov])]
    exprs = [e for _, e in assigns] + outputs
    rational = is_rational_expression(exprs)
    base = _base_symbols(graph, exprs)
    rng = random.Random(seed)
    subs = dict(design.claim.proof_subs)

    def residual(values, dom):
        """(V' by dual numbers − claim, scale) at the point ``values`` in domain ``dom``."""
        point = {s: dom.const(v) for s, v in values.items()}
        for a, b in subs.items():
            point[a] = point[b]
        env = dict(point)
        cache: dict = {}
        for s, e in assigns:
            env[s] = evaluate(e, env, dom, cache)
        rate_vals = {v: evaluate(r, env, dom, cache)[0] for v, r in rates.items()}
        # second pass: tangents seeded by the closed-loop rates
        zero = 0 if rational else dom.const(sp.Integer(0))[0]
        env2 = {s: (val[0], rate_vals.get(s, zero)) for s, val in point.items()}
        cache2: dict = {}
        for s, e in needed:
            env2[s] = evaluate(e, env2, dom, cache2)
        Vd = evaluate(design.lyapunov, env2, dom, cache2)[1]
        tv = evaluate(target, env, dom, cache)[0]
        if rational:
            return (Vd - tv) % P61, 1
        return Vd - tv, max(abs(Vd), abs(tv), 1)

    def residual_at(values):
        def at(digits):
            with mpmath.workdps(digits + 10):
                return residual(values, HighPrecision(digits))
        return at

    done = tried = 0
    worst = 0.0
    most_digits = HP_DIGITS
    undecided = []
    layers = _projection_layers(design, base)
    in_layers = 0
    while done < points and tried < 20 * points:
        tried += 1
        placed = False                 # the projected estimates put inside their layers
        if rational:
            values = {s: sp.Integer(rng.randrange(1, P61)) for s in base}
        else:
            placed = bool(layers) and done % 3 != 0
            values = _real_point(rng, base, layers, done % 3 if placed else 0)
        try:
            if rational:
                resid, _ = residual(values, ModP())
            else:
                verdict, rel, digits = _judge_precisions(residual_at(values))
        except Singular:
            continue
        if rational:
            if resid != 0:
                return _check(IDENTITY, False, "randomised exact identity test",
                             f"residual nonzero modulo 2^61-1 at point {done + 1}",
                             time.perf_counter() - t0)
        else:
            most_digits = max(most_digits, digits)
            if verdict == "nonzero":
                return _check(IDENTITY, False, "randomised high-precision identity test",
                             f"relative residual {rel:.3g} at point {done + 1}, the same at "
                             f"{digits // 2} and {digits} digits", time.perf_counter() - t0)
            if verdict == "undecided":
                undecided.append(done + 1)
            else:
                worst = max(worst, rel)
        in_layers += placed
        done += 1
    if done < points:
        return _check(IDENTITY, False, "randomised identity test",
                      f"only {done} of {points} random points were regular",
                      time.perf_counter() - t0)
    if rational:
        return _passed_mod_p(points, _degree_bound(design, assigns, rates, target), t0)
    if undecided:
        return ProofCheck(IDENTITY, Status.SKIPPED, "randomised high-precision identity test",
                          f"undecided at point(s) {', '.join(map(str, undecided))} even at "
                          f"{HP_MAX_DIGITS} digits (cancellation of huge terms); the exact "
                          "identity decides", time.perf_counter() - t0)
    digits = f"{HP_DIGITS} digits" if most_digits == HP_DIGITS else \
        f"{HP_DIGITS} to {most_digits} digits (doubled until conclusive)"
    where = f" ({in_layers} with every projected estimate inside a boundary layer)" \
        if in_layers else ""
    return _check(IDENTITY, True, "randomised high-precision identity test",
                 f"{points} points at {digits}{where}, dual-number V'; worst relative "
                 f"residual {worst:.1e}", time.perf_counter() - t0)


def _projection_layers(design: Design, base) -> list:
    """(θ̂_j, lo, hi, ε) of every projected estimate component among the symbols ``base``:
    the law's projected branches act only for θ̂_j within ε of the ends of its invariant set
    [lo, hi], which points drawn from [1/4, 5/4] would never reach."""
    names = set(base)
    return [(inv.hat, inv.lo, inv.hi, inv.layer) for inv in design.claim.invariants
            if inv.layer is not None and inv.hat in names]


def _base_symbols(graph, exprs) -> list:
    """The symbols of ``exprs`` that are not intermediates of ``graph`` (the point's
    coordinates), sorted by name."""
    base = set()
    for e in exprs:
        base |= {s for s in sp.sympify(e).free_symbols if not graph.is_intermediate(s)}
    return sorted(base, key=lambda s: s.name)


def _real_point(rng, base, layers=(), side=0) -> dict:
    """A random point with every symbol of ``base`` in [1/4, 5/4] (exact rationals) and, for
    ``side`` 1 or 2, every projected estimate of ``layers`` inside its upper or lower boundary
    layer (:func:`_into_layers`)."""
    values = {s: sp.Rational(rng.randint(250, 1250), 1000) for s in base}
    if side:
        _into_layers(values, layers, side, rng)
    return values


def _into_layers(values, layers, side, rng):
    """Put every projected estimate of ``layers`` at a random point strictly inside its upper
    (``side`` 1) or lower (2) boundary layer."""
    for hat, lo, hi, eps in layers:
        f = sp.Rational(rng.randint(100, 900), 1000) * eps
        values[hat] = hi - f if side == 1 else lo + f


def _degree_bound(design, assigns, rates, target) -> int:
    dom = Degree()
    graph = design.graph
    env = {}
    cache: dict = {}
    base = _base_symbols(graph, [design.lyapunov, target] + [e for _, e in assigns]
                         + list(rates.values()))
    for s in base:
        env[s] = ((1, 0), (0, 0))          # tangent placeholder, fixed below
    for s, e in assigns:
        env[s] = evaluate(e, env, dom, cache)
    rate_deg = {v: evaluate(r, env, dom, cache)[0] for v, r in rates.items()}
    env2 = {s: ((1, 0), rate_deg.get(s, (float("-inf"), 0))) for s in base}
    cache2: dict = {}
    for s, e in graph.assignments([design.lyapunov]):
        env2[s] = evaluate(e, env2, dom, cache2)
    vd = evaluate(design.lyapunov, env2, dom, cache2)[1]
    tg = evaluate(target, env, dom, cache)[0]
    from .evaluate import _dadd
    n, _ = _dadd(vd, tg)
    return int(max(n, 1))


def slack_check(design: Design, slack: Slack) -> ProofCheck:
    """Prove one slack term ≤ 0 by a sign argument (:mod:`.sign`).

    ``passed``: ≤ 0 unconditionally. ``assumed``: ≤ 0 given the slack's assumptions
    (the step from them proven), or resting on an assumption lyapgen cannot use.
    ``failed``: no sign argument found and no assumption to rest on.
    """
    from .sign import prove_nonpositive
    t0 = time.perf_counter()
    res = prove_nonpositive(slack.term, design.graph, slack.given, design.claim.proof_subs)
    what = f"{_short(slack.term, 80)} ({slack.reason})"
    if res.proven and not res.used:
        return ProofCheck(SLACK, Status.PASSED, "sign argument", f"{what}: {res.detail}",
                          time.perf_counter() - t0)
    if res.proven:
        return ProofCheck(SLACK, Status.ASSUMED, "sign argument given an assumption",
                          f"{what}: {res.detail}", time.perf_counter() - t0)
    informal = [a for a in slack.given if a.bound is None]
    if informal:
        names = "; ".join(a.text for a in informal)
        return ProofCheck(SLACK, Status.ASSUMED, "assumption (not checked)",
                          f"{what}: rests on {names}; no sign argument ({res.detail})",
                          time.perf_counter() - t0)
    return ProofCheck(SLACK, Status.FAILED, "sign argument", f"{what}: {res.detail}",
                      time.perf_counter() - t0)


def slack_checks(design: Design) -> list:
    return [slack_check(design, s) for s in design.claim.slack]


def invariance_check(design: Design, inv) -> ProofCheck:
    """Prove an :class:`~lyapgen.design.result.Invariance`: [lo, hi] is invariant for ``hat``.

    Two steps, both exact: (1) the stated ``law`` with ``arg = value`` is the design's rate
    of ``hat`` (their difference expands to 0, intermediates as symbols or all inlined;
    :func:`_differs_at_a_point` refutes a wrong law first, without expanding); (2) with every
    intermediate inlined but ``arg``, and ``arg`` then a free real symbol, the sign prover
    shows ``law ≤ 0`` at ``hat = hi`` and ``−law ≤ 0`` at ``hat = lo`` — for every value of
    ``arg`` and of every other variable, so for every state of the loop. With the rate
    locally Lipschitz (the projection's ramps and C^k layers are) this is Nagumo's
    condition on the faces of the slab lo ≤ hat ≤ hi: ``hat`` never leaves it.
    """
    from .sign import prove_nonpositive
    t0 = time.perf_counter()
    graph = design.graph
    what = f"{inv.text}: {inv.hat}' ≤ 0 at {inv.hat} = {inv.hi}, ≥ 0 at {inv.hat} = {inv.lo}"
    rates = dict(zip(design.controller_states, design.xi_dot))
    if inv.hat not in rates:
        return _check(INVARIANCE, False, "sign argument on the faces",
                      f"{what}: {inv.hat} is not a controller state", time.perf_counter() - t0)
    rate = rates[inv.hat]
    linked = inv.law.xreplace({inv.arg: inv.value})
    if sp.expand(linked - rate) != 0:
        witness = _differs_at_a_point(design, exact(linked), exact(rate))
        if witness:
            return _check(INVARIANCE, False, "sign argument on the faces",
                          f"{what}: the stated law is not the design's rate of {inv.hat} "
                          f"({witness})", time.perf_counter() - t0)
        a, b = graph.inline([linked, rate])
        if sp.expand(a - b) != 0:
            return _check(INVARIANCE, False, "sign argument on the faces",
                          f"{what}: the stated law is not the design's rate of {inv.hat}",
                          time.perf_counter() - t0)
    keep = {inv.arg}
    law = graph.inline([inv.law], keep=lambda v: v in keep)[0]
    T = sp.Symbol("tau_" + str(inv.hat), real=True)
    while T in law.free_symbols:                                  # pragma: no cover
        T = sp.Symbol(T.name + "_", real=True)
    law = exact(law.xreplace({inv.arg: T}))
    faces = []
    for end, sign, rel in ((inv.hi, 1, "≤ 0"), (inv.lo, -1, "≥ 0")):
        at = law.xreplace({inv.hat: end})
        res = prove_nonpositive(sign * at)
        how = res.detail if sign > 0 else f"its negative {res.detail}"
        faces.append((res, f"at {inv.hat} = {end}: {inv.hat}' = {_short(at, 80)} {rel} ({how})"))
    ok = all(r.proven and not r.used for r, _ in faces)
    detail = f"{what} for every {T} (= {_short(inv.value, 40)}) and every other variable; " + \
        "; ".join(d for _, d in faces)
    if ok:
        detail += " — the rate is locally Lipschitz, so the set is invariant (Nagumo)"
    return _check(INVARIANCE, ok, "sign argument on the faces", detail, time.perf_counter() - t0)


def _differs_at_a_point(design: Design, a, b, seed: int = 0):
    """A point where ``a`` and ``b`` (over the design's graph) differ, described, or None.

    Both are evaluated on the graph at random points — one with every projected estimate
    inside the interior of its bounds, one inside its upper and one inside its lower boundary
    layer (where the projected branches act) — at 60 and at 120 digits; they differ where
    the two precisions reproduce one nonzero difference (:func:`_judge_precisions`). A
    cheap refutation before the expansion of both fully inlined: it can only find a real
    difference, and finding none decides nothing."""
    graph = design.graph
    assigns = graph.assignments([a, b])
    base = _base_symbols(graph, [a, b] + [e for _, e in assigns])
    layers = _projection_layers(design, base)
    rng = random.Random(seed)
    for side in (0, 1, 2):
        values = _real_point(rng, base, layers, side)

        def at(digits, values=values):
            with mpmath.workdps(digits + 10):
                dom = HighPrecision(digits)
                env = {s: dom.const(v) for s, v in values.items()}
                cache: dict = {}
                for s, e in assigns:
                    env[s] = evaluate(exact(e), env, dom, cache)
                va, vb = evaluate(a, env, dom, cache)[0], evaluate(b, env, dom, cache)[0]
                return va - vb, max(abs(va), abs(vb), 1)
        try:
            verdict, rel, digits = _judge_precisions(at, max_digits=2 * HP_DIGITS)
        except Exception:         # a point the evaluator cannot take: the expansion decides
            continue
        if verdict == "nonzero":
            where = ("inside the bounds", "in the upper boundary layers",
                     "in the lower boundary layers")[side]
            return (f"they differ at a point {where}: relative difference {rel:.3g}, the same "
                    f"at {digits // 2} and {digits} digits")
    return None


def invariance_checks(design: Design) -> list:
    return [invariance_check(design, inv) for inv in design.claim.invariants]


def assumption_checks(design: Design) -> list:
    """One ``assumed`` line per :class:`~lyapgen.design.result.Assumption` of the claim."""
    return [ProofCheck(ASSUMPTION, Status.ASSUMED, "not checked by lyapgen", a.text)
            for a in design.claim.assumed]


def verify(design: Design, *, points: int = 4, seed: int = 0,
           max_ops: int = 200_000) -> ProofReport:
    """Prove the design's claim; see the module docstring for the two arguments.

    Every check has a :class:`Status`; the report fails (``not report.ok``) only if
    one is ``failed``.
    """
    report = ProofReport(design)
    progress.phase("proving: exact symbolic identity")
    report.checks.append(symbolic_identity(design, max_ops=max_ops))
    progress.phase("proving: randomised identity test")
    report.checks.append(randomized_identity(design, points=points, seed=seed))
    if design.claim.slack:
        progress.phase("proving: slack terms ≤ 0")
    report.checks.extend(slack_checks(design))
    if design.claim.invariants:
        progress.phase("proving: invariant sets")
    report.checks.extend(invariance_checks(design))
    report.checks.extend(assumption_checks(design))
    return report
