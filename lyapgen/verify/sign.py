"""Sign arguments: prove a slack term ≤ 0 exactly, or say that it rests on an assumption.

A slack term (:class:`~lyapgen.design.result.Slack`) is proven ≤ 0 in four steps:

1. **Opaque atoms.** Intermediates are inlined, except those an argument of sign() or
   |·| is made of (a product of them is inlined: ``w = L·Δ`` becomes ``L·Δ``), the
   right-hand sides Δ of the bounds in use, and Euclidean norms: an intermediate
   n = sqrt(a_1² + … + a_k²) of symbols a_j stays a nonnegative symbol with its a_j,
   and n² = Σ a_j² is used in step 4. Each stays a real symbol. Before that, two cheaper
   attempts, each sufficient: every intermediate a free real symbol, then every intermediate
   a max/min argument is made of (a ramp max(0, w·z) ≥ 0 whatever w·z is, so a long chain's
   regressor w and error z stay symbols); ≤ 0 for all values of such symbols is ≤ 0 for the
   actual ones.
2. **Bounds.** For an assumption ``|δ| ≤ Δ`` (``Assumption.bound``) the term must be
   affine in δ; it is replaced by its worst case ``term(δ = 0) + |∂term/∂δ|·Δ`` and Δ
   (≥ 0, as it bounds |δ|) by a nonnegative symbol. For a vector δ = (δ_1, …, δ_m)
   with ``bound = ((δ_1, …, δ_m), Δ)`` (the Euclidean norm |δ| ≤ Δ) the step is
   Cauchy–Schwarz: with c = ∂term/∂δ, cᵀδ ≤ |c||δ| ≤ |c|Δ, so the worst case is
   ``term(δ = 0) + sqrt(Σ c_j²)·Δ``. This step is taken only when the term is not ≤ 0
   without it; the result then holds *given* the assumption.
3. **Cases.** Every symbol inside a sign() or |·| argument or a Piecewise condition is
   split into the cases > 0, = 0, < 0 (a positive symbol p, 0, −p; a nonnegative one
   into p and 0), so that sign(), |·| and Piecewise evaluate; a two-argument max/min
   whose arguments differ by an affine function of one symbol is split where they meet.
4. **Sign sets.** Each case is put over a common denominator; the set of signs
   {−1, 0, 1} an expression can take is computed bottom-up — numbers, symbols with
   their assumptions (gains are positive), even powers (≥ 0), products, and sums all
   of whose terms share a sign — trying the expression as given, expanded and
   factored; a sum that is a quadratic form xᵀQx with rational Q is decided by the
   signs of all principal minors of Q (semidefiniteness, exactly). Failing that, the
   numerator and denominator are reduced modulo each norm's n² − Σ a_j² (a_k² is
   replaced by n² − Σ_{j<k} a_j², an identity on the real domain) and tried again.
   The term is proven when every case's set lies in {−1, 0}.

This is sufficient, not complete: a term it cannot prove is reported as not proven.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass

import sympy as sp

_ALL = frozenset((-1, 0, 1))
_NONPOS = frozenset((-1, 0))
_MAX_CASE_SYMBOLS = 4
_MAX_FORM_SYMBOLS = 8


@dataclass(frozen=True)
class SignResult:
    proven: bool
    used: tuple          # the Assumptions the proof needed (empty: unconditional)
    detail: str


def prove_nonpositive(term, graph=None, given=(), subs=None) -> SignResult:
    """Try to prove ``term ≤ 0`` for all real values of its symbols (see module docstring).

    ``graph`` (a :class:`~lyapgen.design.graph.Graph`) supplies the intermediates'
    definitions; ``given`` the assumptions whose ``bound`` may be used; ``subs`` a
    substitution applied first (a claim's ``proof_subs``).
    """
    from . import exact
    term = exact(term)
    if subs:
        term = term.xreplace(dict(subs))
    bounds = [(a, a.bound) for a in given if getattr(a, "bound", None) is not None]
    keep = set()
    for _, (_, Delta) in bounds:
        if graph is not None and not isinstance(Delta, tuple) and graph.is_intermediate(Delta):
            keep.add(Delta)
    named = _norm_intermediates(term, graph)
    for n, args in named.items():
        keep.add(n)
        keep.update(a for a in args if graph.is_intermediate(a))
    if graph is not None and any(graph.is_intermediate(v) for v in term.free_symbols):
        # first with every intermediate an opaque real symbol: ≤ 0 for all their values
        # proves it for the actual ones, and avoids inlining large laws
        ok, how = _nonpositive(term)
        if ok:
            return SignResult(True, (), how + " (intermediates as free real symbols)")
        # then with the intermediates a max/min argument is made of opaque (a ramp
        # max(0, w·z) of a long chain's regressor w and error z is ≥ 0 whatever w·z is):
        # the same steps on a far smaller expression; all of them inlined if that fails
        e = _inline(term, graph, keep, ramps=True)
        if any(graph.is_intermediate(v) and v not in keep for v in e.free_symbols):
            res = _prove_inlined(e, named, bounds)
            if res.proven:
                return SignResult(True, res.used, res.detail + " (the intermediates of max/min "
                                  "arguments as free real symbols)")
    return _prove_inlined(_inline(term, graph, keep), named, bounds)


def _prove_inlined(e, named, bounds) -> SignResult:
    """Steps 2-4 for the term with its intermediates inlined (step 1 done)."""
    e, norms = _norm_atoms(e, named)
    ok, how = _nonpositive(e, norms=norms)
    if ok:
        return SignResult(True, (), how)
    used = []
    intervals = [(a, b) for a, b in bounds if isinstance(b[1], tuple)]
    bounds = [(a, b) for a, b in bounds if not isinstance(b[1], tuple)]
    if intervals:
        res = _interval_worst_case(e, intervals, norms)
        if res is not None:
            return res
    steps = []
    for a, (delta, Delta) in bounds:
        ds = tuple(delta) if isinstance(delta, (tuple, list)) else (delta,)
        if not e.has(*ds):
            continue
        coeffs = [sp.diff(e, d) for d in ds]
        if any(c.has(*ds) for c in coeffs):
            return SignResult(False, (), f"not affine in {', '.join(map(str, ds))}, so the "
                                         f"bound {a.text} cannot be applied")
        e0 = e.xreplace({d: sp.Integer(0) for d in ds})
        if len(ds) == 1:
            e = e0 + sp.Abs(coeffs[0]) * Delta
        else:
            # Cauchy–Schwarz: cᵀδ ≤ |c||δ| ≤ |c|Δ (Euclidean norms)
            e = e0 + sp.sqrt(sp.Add(*[c ** 2 for c in coeffs])) * Delta
            steps.append(f"Cauchy–Schwarz cᵀδ ≤ |c||δ| ≤ |c|Δ over ({', '.join(map(str, ds))})")
        used.append(a)
    if not used:
        return SignResult(False, (), how)
    nonneg = {}
    for a in used:
        Delta = a.bound[1]
        if Delta.is_number:
            if not Delta >= 0:
                return SignResult(False, (), f"the bound {a.text} has Δ = {Delta} < 0")
            continue
        if Delta.is_Symbol:
            nonneg[Delta] = sp.Dummy(Delta.name, nonnegative=True)
        else:
            nonneg[Delta] = sp.Dummy("Delta", nonnegative=True)
    e = e.xreplace(nonneg)
    e, norms = _norm_atoms(e, dict(norms))
    ok, how = _nonpositive(e, norms=norms)
    names = ", ".join(a.text for a in used)
    step = "; ".join(steps) + "; " if steps else ""
    if ok:
        return SignResult(True, tuple(used), f"worst case over {names}: {step}{how}")
    return SignResult(False, (), f"not ≤ 0 even in the worst case over {names}: {step}{how}")


def _norm_args(d):
    """(a_1, …, a_k) if ``d`` is sqrt(a_1² + … + a_k²) with symbols a_j (k ≥ 2), else None."""
    if not (d.is_Pow and d.exp == sp.Rational(1, 2) and d.base.is_Add):
        return None
    args = []
    for t in d.base.args:
        if t.is_number and t.is_positive:           # a constant c = (√c)²
            args.append(sp.sqrt(t))
            continue
        if not (t.is_Pow and t.exp == 2 and t.base.is_Symbol):
            return None
        args.append(t.base)
    return tuple(args) if len(args) >= 2 and any(a.is_Symbol for a in args) else None


def _norm_intermediates(term, graph) -> dict:
    """{n: (a_1, …)} for the intermediates the term needs that are Euclidean norms."""
    if graph is None:
        return {}
    out = {}
    for s, d in graph.assignments([term]):
        args = _norm_args(sp.sympify(d))
        if args is not None:
            out[s] = args
    return out


def _norm_atoms(e, named):
    """Replace every Euclidean norm in ``e`` — a named one (an intermediate n, or its
    definition sqrt(Σ a_j²)) or any other sqrt(Σ a_j²) of symbols — by a nonnegative
    symbol. Returns (e, norms) with norms a tuple of (symbol, (a_1, …)): n² = Σ a_j²."""
    by_args, sub = {}, {}
    for n, args in named.items():
        if isinstance(n, sp.Dummy) and n.is_nonnegative:
            by_args[args] = n
            continue
        dn = sp.Dummy(n.name, nonnegative=True)
        by_args[args] = dn
        sub[n] = dn
    e = e.xreplace(sub) if sub else e
    for f in sorted(e.atoms(sp.Pow), key=sp.default_sort_key):
        args = _norm_args(f)
        if args is None:
            continue
        if args not in by_args:
            by_args[args] = sp.Dummy("norm", nonnegative=True)
        sub[f] = by_args[args]
        e = e.xreplace({f: by_args[args]})
    return e, tuple((n, args) for args, n in by_args.items())


def _interval_worst_case(e, intervals, norms=()):
    """lo ≤ θ ≤ hi (``Assumption.bound = (θ, (lo, hi))``) for a term affine in θ: the term is
    ≤ 0 on the interval iff it is at both ends. Returns a SignResult, or None if it does
    not apply (not affine, or an end not proven)."""
    used, ends = [], [e]
    for a, (theta, (lo, hi)) in intervals:
        if not e.has(theta):
            continue
        if any(sp.diff(x, theta).has(theta) for x in ends):
            return None
        ends = [x.xreplace({theta: v}) for x in ends for v in (lo, hi)]
        used.append(a)
    if not used:
        return None
    hows = []
    for x in ends:
        ok, how = _nonpositive(x, norms=norms)
        if not ok:
            return SignResult(False, (), f"at an end of the interval: {how}")
        hows.append(how)
    names = ", ".join(a.text for a in used)
    return SignResult(True, tuple(used), f"affine in the bounded parameters, ≤ 0 at both ends of "
                                         f"{names} ({len(ends)} ends): {hows[0]}")


def _ramp_cases(e, general=False):
    """Substitutions splitting max(0, u) / min(0, u) — or a Piecewise condition u ≤ 0 (<, >,
    ≥) — with u = a(s − s0) affine in one real symbol s into u ≤ 0 and u > 0 (s = s0 ∓ p/a
    with p ≥ 0 or p > 0), so that each case evaluates the ramp (the condition) and keeps the
    relation of s to s0 in every other factor. With ``general`` a two-argument
    max(a, b) / min(a, b) likewise with u = a − b."""
    cands = []
    for f in sorted(e.atoms(sp.Max, sp.Min), key=sp.default_sort_key):
        if len(f.args) != 2:
            continue
        if 0 in f.args:
            cands.append(f.args[0] if f.args[1] == 0 else f.args[1])
        elif general:
            cands.append(f.args[0] - f.args[1])   # max(a, b): split where a = b
    for f in sorted(e.atoms(sp.Piecewise), key=sp.default_sort_key):
        for _, cond in f.args:       # a condition u ≤ 0 (<, >, ≥): split where u = 0
            if isinstance(cond, sp.core.relational.Relational) and \
                    not isinstance(cond, (sp.Eq, sp.Ne)):
                cands.append(cond.lhs - cond.rhs)
    for u in cands:
        syms = [s for s in u.free_symbols if not (s.is_positive or s.is_negative)]
        if len(syms) != 1:
            continue
        s = syms[0]
        a = sp.diff(u, s)
        if a.free_symbols or a == 0 or sp.diff(a, s) != 0:
            continue
        s0 = s - u / a
        p = sp.Dummy("p", positive=True)
        q = sp.Dummy("q", nonnegative=True)
        sg = 1 if a > 0 else -1
        return [{s: sp.expand(s0 + sg * p)}, {s: sp.expand(s0 - sg * q)}]
    return None


def _inline(term, graph, keep, ramps=False) -> sp.Expr:
    """Inline intermediates, keeping those sign()/|·| arguments are made of (step 1), with
    ``ramps`` also those of max/min arguments."""
    if graph is None:
        return term
    from . import exact
    keep = set(keep)
    e = term
    kinds = (sp.sign, sp.Abs, sp.Max, sp.Min) if ramps else (sp.sign, sp.Abs)
    for _ in range(64):
        changed = False
        for f in sorted(e.atoms(*kinds), key=sp.default_sort_key):
            if ramps and isinstance(f, (sp.Max, sp.Min)):
                syms = set().union(*(a.free_symbols for a in f.args))
                for s in sorted(syms, key=sp.default_sort_key):
                    if graph.is_intermediate(s):
                        keep.add(s)
                continue
            for s in sorted(f.args[0].free_symbols, key=sp.default_sort_key):
                if not graph.is_intermediate(s) or s in keep:
                    continue
                d = graph.definition(s)
                if _is_renaming(d, graph):
                    e = e.xreplace({s: exact(d)})
                    changed = True
                else:
                    keep.add(s)
        if changed:
            continue
        inner = {s for s in e.free_symbols if graph.is_intermediate(s) and s not in keep}
        if inner:
            e = e.xreplace({s: exact(graph.definition(s)) for s in inner})
            changed = True
        if not changed:
            return e
    return graph.inline([e], keep=lambda s: s in keep)[0]  # pragma: no cover - deep graphs


def _is_renaming(d, graph) -> bool:
    """A product of numbers and intermediates (``w = L·Δ``): inlined inside sign()/|·|."""
    factors = sp.Mul.make_args(d)
    return any(graph.is_intermediate(f) for f in factors) and \
        all(f.is_number or graph.is_intermediate(f) for f in factors)


def _nonpositive(e, depth=0, norms=()) -> tuple:
    """(True, how) if e ≤ 0 in every sign case of its sign()/|·| arguments and Piecewise
    conditions (steps 3-4), after splitting each ramp max(0, u), min(0, u) (and two-argument
    max/min) with u affine in one symbol at u = 0. ``norms``: (n, (a_1, …)) with
    n² = Σ a_j², for the reduction of step 4."""
    ramps = _ramp_cases(e) if depth < 6 else None
    if ramps:
        return _split_ramps(e, ramps, depth, norms, "ramps max(0, u)/min(0, u) split at u = 0")
    ok, how = _case_split(e, norms)
    if not ok and depth < 6:
        # a max(a, b)/min(a, b) the sign sets could not bound: split where a = b
        general = _ramp_cases(e, general=True)
        if general:
            ok2, how2 = _split_ramps(e, general, depth, norms, "max/min split where its "
                                                               "arguments meet")
            if ok2:
                return ok2, how2
    return ok, how


def _split_ramps(e, ramps, depth, norms, what):
    for sub in ramps:
        sub_norms = tuple((n.xreplace(sub), tuple(a.xreplace(sub) for a in args))
                          for n, args in norms)
        ok, how = _nonpositive(e.xreplace(sub), depth + 1, sub_norms)
        if not ok:
            return False, how
    return True, how + f" ({what})" * (depth == 0)


def _case_split(e, norms) -> tuple:
    """Steps 3-4 for an expression without ramps to split."""
    split = {s for f in e.atoms(sp.sign, sp.Abs) for s in f.args[0].free_symbols}
    for f in e.atoms(sp.Piecewise):
        for _, cond in f.args:
            split |= getattr(cond, "free_symbols", set())
    split = sorted(split, key=sp.default_sort_key)
    if len(split) > _MAX_CASE_SYMBOLS:
        return False, f"too many symbols under sign()/|·| ({len(split)})"
    cases = [()]
    if split:
        cases = list(itertools.product(*[_cases(s) for s in split]))
    reduced = squared = False
    for case in cases:
        sub = dict(zip(split, case))
        c = e.xreplace(sub) if case else e
        if _signs(sp.together(c)) <= _NONPOS:
            continue
        case_norms = tuple((n.xreplace(sub), tuple(a.xreplace(sub) for a in args))
                           for n, args in norms)
        r = _reduce_norms(c, case_norms) if case_norms else None
        if r is not None and _signs(r) <= _NONPOS:
            reduced = True
            continue
        sq = _compare_squares(c, case_norms) if case_norms else None
        if sq is not None and sq <= _NONPOS:
            squared = True
            continue
        what = ""
        if case:
            what = " in the case " + ", ".join(f"{s} {_case_name(v)}"
                                               for s, v in zip(split, case))
        return False, f"no sign argument shows {_short(c)} ≤ 0{what}"
    how = "≤ 0 by sign rules (even powers, nonnegative factors, semidefinite quadratic forms)"
    if reduced:
        how += " with |a|² = Σ a_j² for the Euclidean norms"
    if squared:
        how += (" with P − Q of the sign of P² − Q² for P, Q ≥ 0 and |a|² = Σ a_j² for the "
                "Euclidean norms")
    if split:
        how += f" in each of {len(cases)} sign cases of {', '.join(map(str, split))}"
    return True, how


def _reduce_norms(c, norms):
    """c with numerator and denominator reduced modulo n² − Σ a_j² for each norm (the last
    a_j that is ± a symbol is eliminated above degree 1), or None if nothing changed."""
    num, den = sp.fraction(sp.together(c))
    changed = False
    for n, args in norms:
        var = None
        for k in range(len(args) - 1, -1, -1):
            a = args[k]
            if a.is_Symbol or (-a).is_Symbol:
                var, others = (a if a.is_Symbol else -a), args[:k] + args[k + 1:]
                break
        if var is None or any(o.has(var) for o in others) or n.has(var):
            continue
        R = n ** 2 - sp.Add(*[o ** 2 for o in others])
        for which in (0, 1):
            p = (num, den)[which]
            q = _reduce_square(p, var, R)
            if q is not None:
                changed = True
                num, den = (q, den) if which == 0 else (num, q)
    if not changed:
        return None
    return num * den ** -1


def _compare_squares(c, norms):
    """The signs of ``c`` (a superset), a factor at a time: a factor P − Q of its numerator or
    denominator with a norm atom n in it, whose terms all have a sign (P the sum of the
    terms ≥ 0, Q minus the sum of those ≤ 0), has the sign of P² − Q² = (P − Q)(P + Q)
    (P + Q ≥ 0; P + Q = 0 forces P = Q = 0), and P² − Q² is reduced with n² = Σ a_j².
    A factor A + T (or −A + T) with A ≥ 0 by the sign sets and T of unknown sign is ≥ 0
    (≤ 0) when A² − T² ≥ 0, as A ≥ |T| then. This proves, e.g., √(a² + ε²) ≥ ε,
    √(a² + ε²) ≤ |a| + ε and t + √(t² + m²) > 0. None if some factor has no sign."""
    num, den = sp.fraction(sp.together(c))
    out = frozenset((1,))
    changed = False
    for part, inverse in ((num, False), (den, True)):
        for f in sp.Mul.make_args(sp.factor(part)):
            base, k = (f.base, f.exp) if f.is_Pow and f.exp.is_Integer else (f, sp.Integer(1))
            sf = _signs(f)
            if sf == _ALL and base.is_Add and any(base.has(n) for n, _ in norms):
                sb = _squared_sign(base, norms)
                if sb is None:
                    return None
                changed = True
                sf = frozenset(abs(x) for x in sb) if k.is_even else sb
                if k < 0:
                    sf = sf - {0}
            if sf == _ALL:
                return None
            out = _mul(out, sf - {0} if inverse else sf)
    return out if changed else None


def _squared_sign(base, norms):
    """The signs of P − Q (see :func:`_compare_squares`), or None."""
    P, Q, T = [], [], []
    for t in sp.Add.make_args(base):
        st = _signs(t)
        if st <= frozenset((0, 1)):
            P.append(t)
        elif st <= _NONPOS:
            Q.append(-t)
        else:
            T.append(t)
    if not T:
        return _reduced_signs(sp.Add(*P) ** 2 - sp.Add(*Q) ** 2, norms)
    # A ± T with A ≥ 0 and A² ≥ T²: A ≥ |T|, so A + T ≥ 0 (−A + T ≤ 0); > 0 if A² > T²
    if P and Q or not (P or Q):
        return None
    out = _reduced_signs((sp.Add(*P) + sp.Add(*Q)) ** 2 - sp.Add(*T) ** 2, norms)
    if out is None or not out <= frozenset((0, 1)):
        return None
    out = frozenset((1,)) if out == frozenset((1,)) else frozenset((0, 1))
    return out if P else frozenset(-x for x in out)


def _reduced_signs(R, norms):
    """The signs of R with n² = Σ a_j² for each norm, or None if unknown."""
    R = sp.expand(R)
    for n, args in norms:
        q = _reduce_square(R, n, sp.Add(*[a ** 2 for a in args]))
        if q is not None:
            R = q
    out = _signs(R)
    if out == _ALL:
        out = _signs(sp.factor(R))
    return None if out == _ALL else out


def _reduce_square(p, var, R):
    """p with var² replaced by R (p a polynomial in var), or None if p has no var²."""
    p = sp.expand(p)
    try:
        P = sp.Poly(p, var)
    except sp.PolynomialError:
        return None
    if P.degree() < 2:
        return None
    return sp.expand(sp.Add(*[c * var ** (k % 2) * R ** (k // 2) for (k,), c in P.terms()]))


def _cases(s):
    if s.is_positive:
        return (s,)
    p = sp.Dummy(s.name, positive=True)
    if s.is_nonnegative:
        return (p, sp.Integer(0))
    return (p, sp.Integer(0), -p)


def _case_name(v) -> str:
    if v == 0:
        return "= 0"
    return "< 0" if v.could_extract_minus_sign() else "> 0"


def _short(e, n=120) -> str:
    s = str(e)
    return s if len(s) <= n else s[:n] + "..."


def _mul(a, b):
    return frozenset(x * y for x in a for y in b)


def _signs(e, depth=0) -> frozenset:
    """The signs e can take for real values of its symbols (a superset; _ALL if unknown)."""
    if e.is_number:
        if e.is_zero:
            return frozenset((0,))
        if e.is_positive:
            return frozenset((1,))
        if e.is_negative:
            return frozenset((-1,))
        return _ALL
    if e.is_Symbol:
        if e.is_positive:
            return frozenset((1,))
        if e.is_negative:
            return frozenset((-1,))
        if e.is_nonnegative:
            return frozenset((0, 1))
        if e.is_nonpositive:
            return frozenset((-1, 0))
        return _ALL
    if e.is_Pow:
        b, k = e.args
        sb = _signs(b, depth)
        if k.is_Integer:
            if k.is_even:
                out = frozenset(abs(x) for x in sb)
            else:
                out = sb
            return out - {0} if k < 0 else out
        if k.is_Rational and sb <= frozenset((0, 1)):
            return sb - {0} if k < 0 else sb
        return _ALL
    if e.is_Mul:
        out = frozenset((1,))
        for f in e.args:
            out = _mul(out, _signs(f, depth))
        return out
    if isinstance(e, (sp.Abs,)):
        return frozenset((0, 1))
    if isinstance(e, (sp.Min, sp.Max)):
        return _minmax_signs(e, depth)
    if isinstance(e, sp.Piecewise):
        # whichever branch is taken: the union of the branches' sign sets
        out = frozenset()
        for v, _ in e.args:
            out |= _signs(v, depth)
        return out
    if isinstance(e, sp.exp):
        return frozenset((1,))
    if e.is_Add:
        out = _sum_signs([_signs(t, depth) for t in e.args])
        if out == _ALL:
            out = _bound_minmax(e, depth)
        if out == _ALL and depth < 2:
            for form in (sp.factor(e), sp.expand(e)):
                if form != e:
                    out = _signs(form, depth + 1)
                    if out != _ALL:
                        break
        if out == _ALL:
            out = _quadratic_form_signs(e)
        return out
    if e.is_nonpositive:
        return _NONPOS
    if e.is_nonnegative:
        return frozenset((0, 1))
    return _ALL


def _quadratic_form_signs(e) -> frozenset:
    """Signs of a quadratic form xᵀQx with rational Q (every principal minor, exactly)."""
    e = sp.expand(e)
    xs = sorted(e.free_symbols, key=sp.default_sort_key)
    if not xs or len(xs) > _MAX_FORM_SYMBOLS:
        return _ALL
    try:
        poly = sp.Poly(e, *xs)
    except sp.PolynomialError:
        return _ALL
    if not poly.is_homogeneous or poly.total_degree() != 2 or \
            not all(c.is_Rational for c in poly.coeffs()):
        return _ALL
    n = len(xs)
    Q = sp.zeros(n, n)
    for i in range(n):
        for j in range(n):
            Q[i, j] = sp.diff(e, xs[i], xs[j]) / 2
    for sign, out in ((-1, _NONPOS), (1, frozenset((0, 1)))):
        M = sign * Q
        if all(M.extract(list(idx), list(idx)).det() >= 0
               for r in range(1, n + 1) for idx in itertools.combinations(range(n), r)):
            return out
    return _ALL


def _minmax_signs(e, depth) -> frozenset:
    """min(a, b, ...) ≤ each argument, ≥ 0 if all are; max the other way round. The numbers
    first: one argument of the sign that decides (max(0, w) ≥ 0) spares the others."""
    lo, hi = (_NONPOS, frozenset((0, 1))) if isinstance(e, sp.Min) else \
        (frozenset((0, 1)), _NONPOS)
    parts = []
    for a in sorted(e.args, key=lambda a: not a.is_number):
        p = _signs(a, depth)
        if p <= lo:
            return lo
        parts.append(p)
    if all(p <= hi for p in parts):
        return hi
    return _ALL


def _bound_minmax(e, depth) -> frozenset:
    """A sum R + k·m with one min/max m and a factor k of known sign: k·min(S) ≤ k·s for
    every s ∈ S when k > 0 (≥ when k < 0; max the other way round), so R + k·s ≤ 0 for
    one s proves e ≤ 0 (≥ 0 likewise)."""
    terms = sp.Add.make_args(e)
    found = []
    for i, t in enumerate(terms):
        for f in sp.Mul.make_args(t):
            if isinstance(f, (sp.Min, sp.Max)):
                k = t / f
                if not k.has(sp.Min, sp.Max):
                    found.append((i, f, k))
    if len(found) != 1:
        return _ALL
    i, m, k = found[0]
    sk = _signs(k, depth + 1)
    if sk not in (frozenset((1,)), frozenset((-1,))):
        return _ALL
    rest = sp.Add(*[t for j, t in enumerate(terms) if j != i])
    # k·m ≤ k·s for all s (upper bound) when (min, k > 0) or (max, k < 0)
    upper = isinstance(m, sp.Min) == (sk == frozenset((1,)))
    want = _NONPOS if upper else frozenset((0, 1))
    for a in m.args:
        cand = sp.expand(rest + k * a)
        if _signs(cand, depth + 1) <= want:
            return want
    return _ALL


def _sum_signs(parts) -> frozenset:
    if all(p <= frozenset((0, 1)) for p in parts):
        return frozenset((1,)) if any(p == frozenset((1,)) for p in parts) else frozenset((0, 1))
    if all(p <= _NONPOS for p in parts):
        return frozenset((-1,)) if any(p == frozenset((-1,)) for p in parts) else _NONPOS
    return _ALL
