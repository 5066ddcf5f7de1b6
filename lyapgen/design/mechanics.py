"""Lagrangian mechanics of a plant file: D(q), C(q, q'), G(q) and the regressor.

For ``coordinates`` q with velocities q' (docs/plant-file.md §1) the equations of motion are

    D(q) q'' + C(q, q') q' + G(q) = u,

with D = ∂²T/∂q'² (or the given ``inertia_matrix``), G = ∂P/∂q and C from the
Christoffel symbols of the first kind (docs/theory.md §7),

    C_kj = Σ_i ½ (∂D_kj/∂q_i + ∂D_ki/∂q_j − ∂D_ij/∂q_k) q_i',

so that Ḋ − 2C is skew-symmetric. :func:`mechanics` derives them and refuses,
with the file, key and line, a kinetic energy that is not a quadratic form in the
velocities, an inertia matrix that is not symmetric or not positive definite at
the nominal (and the simulated true) parameters.

:func:`regressor` writes D a + C v + G = Y(q, q', v, a) θ + Y0(q, q', v, a)
with θ a minimal (base) set of lumped parameters: combinations of the unknown
physical parameters in which the dynamics are linear, with the columns of Y
linearly independent as functions.

Trigonometric functions of the coordinates are put in one canonical form
(``expand_trig`` and sin² = 1 − cos²), so that D is free of spurious
dependencies (a planar arm's D depends on cos q2 only) and every later identity
is a polynomial identity that plain expansion proves.
"""
from __future__ import annotations

import random
from dataclasses import dataclass

import sympy as sp

from ..errors import DesignError, InternalError
from ..plant.model import Plant
from ..plant.model import design_error as _err

PD_SAMPLES = 64          # sample configurations for the positive-definiteness check
RANK_SAMPLES = 12        # sample points per unknown column for the base-parameter rank
RANK_TOL = 1e-9


@dataclass(frozen=True)
class Mechanics:
    """D(q) q'' + C(q, q') q' + G(q) = u, with the unknown parameters as symbols."""

    q: tuple
    qd: tuple
    D: sp.Matrix
    C: sp.Matrix
    G: sp.Matrix
    unknowns: tuple          # the unknown physical parameters (symbols), plant order
    source: str              # "kinetic_energy" or "inertia_matrix": the key D comes from

    @property
    def n(self) -> int:
        return len(self.q)

    def D_dot(self) -> sp.Matrix:
        """Ḋ = Σ_i ∂D/∂q_i q_i'."""
        return sp.Matrix(self.n, self.n, lambda a, b: sp.expand(sp.Add(
            *[sp.diff(self.D[a, b], qi) * vi for qi, vi in zip(self.q, self.qd)])))

    def skew_residual(self) -> sp.Matrix:
        """N + Nᵀ with N = Ḋ − 2C, expanded: the zero matrix iff N is skew."""
        N = self.D_dot() - 2 * self.C
        return sp.Matrix(self.n, self.n, lambda a, b: sp.expand(N[a, b] + N[b, a]))

    def equations(self, qdd) -> sp.Matrix:
        """D q'' + C q' + G for the accelerations ``qdd``."""
        return self.D * sp.Matrix(qdd) + self.C * sp.Matrix(self.qd) + self.G


# -- canonical trigonometric form ---------------------------------------------
def canonical(expr, q) -> sp.Expr:
    """Expand sin/cos of sums of coordinates and reduce sin(q_i)² to 1 − cos(q_i)².

    The result is a polynomial of degree ≤ 1 in each sin(q_i) — a unique form
    for trigonometric polynomials, so equal functions give equal expressions.
    """
    e = sp.expand(sp.expand_trig(sp.expand(expr)))
    S = {sp.sin(qi): sp.Symbol(f"lg_S{k}", real=True) for k, qi in enumerate(q)}
    Cs = {sp.cos(qi): sp.Symbol(f"lg_C{k}", real=True) for k, qi in enumerate(q)}
    e = e.xreplace({**S, **Cs})
    back = {v: k for k, v in {**S, **Cs}.items()}
    pairs = [(S[sp.sin(qi)], Cs[sp.cos(qi)]) for qi in q]
    for _ in range(64):
        changed = False
        rep = {}
        for p in e.atoms(sp.Pow):
            for s, c in pairs:
                if p.base == s and p.exp.is_Integer and p.exp >= 2:
                    k = int(p.exp)
                    rep[p] = s ** (k % 2) * (1 - c ** 2) ** (k // 2)
        if rep:
            e = sp.expand(e.xreplace(rep))
            changed = True
        if not changed:
            break
    return e.xreplace(back)


# -- derivation -----------------------------------------------------------------
def mechanics(plant: Plant, *, check_definite: bool = True) -> Mechanics:
    """Derive D, C, G from the plant file and check them (see the module docstring).

    Raises
    ------
    DesignError
        T not a quadratic form in the velocities; D not symmetric; D not positive
        definite at the nominal parameters or at the true ones of ``simulation``;
        Ḋ − 2C not skew (an internal check).
    """
    q, qd = plant.coordinates, plant.velocities
    n = len(q)
    if plant.kinetic_energy is not None:
        source = "kinetic_energy"
        T = _check_quadratic(plant, q, qd, plant.kinetic_energy)
        D = sp.Matrix(n, n, lambda a, b: canonical(sp.diff(T, qd[a], qd[b]), q))
    else:
        source = "inertia_matrix"
        D = plant.inertia_matrix.applyfunc(lambda e: canonical(e, q))
        for a in range(n):
            for b in range(a + 1, n):
                if sp.expand(D[a, b] - D[b, a]) != 0:
                    raise _err(plant, source, f"the inertia matrix is not symmetric: entry "
                                              f"({a + 1}, {b + 1}) = {plant.inertia_matrix[a, b]} "
                                              f"but ({b + 1}, {a + 1}) = "
                                              f"{plant.inertia_matrix[b, a]}")
        D = sp.Matrix(n, n, lambda a, b: D[min(a, b), max(a, b)])
    P = canonical(plant.potential_energy, q)
    G = sp.Matrix([canonical(sp.diff(P, qk), q) for qk in q])
    C = christoffel(D, q, qd)
    mech = Mechanics(tuple(q), tuple(qd), D, C, G, plant.unknowns, source)
    bad = [(a, b) for a in range(n) for b in range(n) if mech.skew_residual()[a, b] != 0]
    if bad:  # pragma: no cover - holds by construction for a symmetric D
        raise InternalError(f"Ḋ − 2C is not skew-symmetric at {bad} (the Christoffel "
                            "construction guarantees it)")
    if check_definite:
        nominal = {p.symbol: p.nominal for p in plant.unknown_parameters}
        check_positive_definite(plant, mech, nominal, "the nominal parameters")
        if plant.simulation is not None and plant.unknowns:
            check_positive_definite(plant, mech, dict(plant.simulation.parameters),
                                    "the true parameters of simulation.parameters")
    return mech


def christoffel(D: sp.Matrix, q, qd) -> sp.Matrix:
    """C(q, q') from the Christoffel symbols of the first kind of D."""
    n = len(q)
    dD = [D.diff(qi) for qi in q]
    return sp.Matrix(n, n, lambda k, j: sp.expand(sp.Add(*[
        sp.Rational(1, 2) * (dD[i][k, j] + dD[j][k, i] - dD[k][i, j]) * qd[i] for i in range(n)])))


def _check_quadratic(plant: Plant, q, qd, T) -> sp.Expr:
    key = "kinetic_energy"
    T = sp.expand(T)
    for term in sp.Add.make_args(T):
        if not term.has(*qd):
            raise _err(plant, key, f"the term {term} does not contain a velocity: the kinetic "
                                   "energy must be a quadratic form ½q'ᵀD(q)q' in the velocities "
                                   f"({', '.join(v.name for v in qd)})")
        try:
            poly = sp.Poly(term, *qd)
        except sp.PolynomialError:
            poly = None
        if poly is None or any(poly.coeffs()[0].has(v) for v in qd):
            raise _err(plant, key, f"the term {term} is not polynomial in the velocities: the "
                                   "kinetic energy must be a quadratic form ½q'ᵀD(q)q'")
        deg = poly.total_degree()
        if deg != 2:
            raise _err(plant, key, f"the term {term} has degree {deg} in the velocities: the "
                                   "kinetic energy must be a quadratic form ½q'ᵀD(q)q' (degree "
                                   "exactly 2, no linear or velocity-free terms)")
    return T


def check_positive_definite(plant: Plant, mech: Mechanics, values: dict, where: str) -> None:
    """D(q) ≻ 0 at parameter ``values``: exactly if D is constant, else at sample points."""
    import numpy as np

    D = mech.D.xreplace(values)
    q = [qi for qi in mech.q if D.has(qi)]
    free = D.free_symbols - set(mech.q)
    if free:
        names = ", ".join(sorted(s.name for s in free))
        raise _err(plant, mech.source, f"the inertia matrix depends on {names}, which is not a "
                                       "coordinate or a parameter")
    shown = ", ".join(f"{k.name} = {v}" for k, v in values.items()) or "all parameters known"
    if not q:
        for k in range(1, mech.n + 1):
            minor = sp.nsimplify(D[:k, :k].det()) if D.is_zero_matrix is False else sp.Integer(0)
            if not minor > 0:
                raise _err(plant, mech.source, f"the inertia matrix {D.tolist()} is not positive "
                                               f"definite at {where} ({shown}): its leading "
                                               f"{k}x{k} minor is {minor}")
        return
    f = sp.lambdify(q, D, modules="numpy")
    rng = random.Random(12345)
    points = [[0.0] * len(q)] + [[rng.uniform(-3.2, 3.2) for _ in q] for _ in range(PD_SAMPLES)]
    for pt in points:
        M = np.array(f(*pt), dtype=float)
        lam = float(np.min(np.linalg.eigvalsh(0.5 * (M + M.T))))
        if not lam > 1e-12 * max(1.0, float(np.max(np.abs(M)))):
            at = ", ".join(f"{s.name} = {v:.3g}" for s, v in zip(q, pt))
            raise _err(plant, mech.source, f"the inertia matrix D(q) is not positive definite at "
                                           f"{where} ({shown}): at {at} its smallest eigenvalue "
                                           f"is {lam:.3g}")


# -- the regressor ----------------------------------------------------------------
@dataclass(frozen=True)
class Regressor:
    """D a + C v + G = Y θ + Y0 with θ = ``lumped`` (functions of the physical parameters).

    ``Y`` has one column per base parameter, linearly independent as functions
    of (q, q', v, a); ``Y0`` is the part free of unknown parameters.
    ``merged[j]`` lists (coefficient, monomial) pairs: θ_j = Σ coefficient·monomial.
    """

    Y: sp.Matrix
    Y0: sp.Matrix
    lumped: tuple
    merged: tuple
    v: tuple
    a: tuple
    monomials: tuple         # every parameter monomial found before the reduction
    base: tuple = ()         # the monomials whose columns form Y (one per base parameter)


def _split_term(term, unknowns):
    """term = (numeric·state part, parameter monomial), or None if a factor mixes both."""
    coeff, factors = term.as_coeff_mul()
    par, state = [], []
    uset = set(unknowns)
    for f in factors:
        fs = f.free_symbols
        if not fs & uset:
            state.append(f)
        elif fs <= uset:
            par.append(f)
        else:
            return None, f
    return (coeff * sp.Mul(*state), sp.Mul(*par)), None


def regressor(plant: Plant, mech: Mechanics) -> Regressor:
    """Linear parameterisation of D a + C v + G in a minimal set of lumped parameters.

    Each expanded term is split into a monomial of the unknown parameters and a
    function of the coordinates, velocities and the placeholders v, a. A factor
    that mixes the two (``sin(q1 + l)``) is first expanded trigonometrically; if
    it still mixes them the dynamics have no linear parameterisation and the
    plant is refused. Columns that are linearly dependent as functions (numeric
    rank at random points, then an exact rational combination proven by
    expansion) are merged into base parameters.
    """
    n = mech.n
    unknowns = mech.unknowns
    v = tuple(sp.Symbol(f"lg_v{k + 1}", real=True) for k in range(n))
    a = tuple(sp.Symbol(f"lg_a{k + 1}", real=True) for k in range(n))
    W = mech.D * sp.Matrix(a) + mech.C * sp.Matrix(v) + mech.G
    cols: dict = {}          # monomial -> list of n expressions
    order: list = []
    Y0 = [sp.Integer(0)] * n
    for k in range(n):
        for term in sp.Add.make_args(sp.expand(W[k])):
            split, bad = _split_term(term, unknowns)
            if split is None:
                alt = sp.expand(sp.expand_trig(term), power_exp=True, log=True, force=True)
                parts = [_split_term(t, unknowns) for t in sp.Add.make_args(alt)]
                if any(p[0] is None for p in parts):
                    raise _nonlinear(plant, mech, bad)
                splits = [p[0] for p in parts]
            else:
                splits = [split]
            for fn, mono in splits:
                if mono == 1:
                    Y0[k] += fn
                    continue
                if mono not in cols:
                    cols[mono] = [sp.Integer(0)] * n
                    order.append(mono)
                cols[mono][k] += fn
    order = sorted(order, key=lambda m: (sp.Poly(m, *unknowns).total_degree()
                                         if m.is_polynomial(*unknowns) else 99,
                                         sp.default_sort_key(m)))
    for m in order:
        cols[m] = [sp.expand(e) for e in cols[m]]
    order = [m for m in order if any(e != 0 for e in cols[m])]
    if not order:
        Y0 = sp.Matrix([sp.expand(e) for e in Y0])
        return Regressor(sp.zeros(n, 0), Y0, (), (), v, a, (), ())
    base, merged = _reduce(mech, cols, order, v, a)
    lumped = tuple(sp.Add(*[c * m for c, m in merged[j]]) for j in range(len(base)))
    Y = sp.Matrix(n, len(base), lambda k, j: cols[base[j]][k])
    return Regressor(Y, sp.Matrix([sp.expand(e) for e in Y0]), lumped,
                     tuple(tuple(mj) for mj in merged), v, a, tuple(order), tuple(base))


def _nonlinear(plant: Plant, mech: Mechanics, factor) -> DesignError:
    pars = sorted((s.name for s in factor.free_symbols & set(mech.unknowns)))
    key = mech.source
    if plant.potential_energy is not None and any(
            plant.potential_energy.has(s) for s in factor.free_symbols & set(mech.unknowns)) \
            and not (mech.D.has(*[s for s in factor.free_symbols & set(mech.unknowns)])):
        key = "potential_energy"
    return _err(plant, key, f"the unknown parameter(s) {', '.join(pars)} enter the dynamics "
                            f"through {factor}, mixed with the coordinates or velocities; the "
                            "dynamics are not linear in any combination of the parameters, so "
                            "no regressor (linear reparameterisation) exists")


def _reduce(mech: Mechanics, cols: dict, order: list, v, a):
    """Greedy base columns + exact combinations of the dependent ones."""
    import numpy as np

    vars_ = list(mech.q) + list(mech.qd) + list(v) + list(a)
    fns = {m: sp.lambdify(vars_, cols[m], modules="numpy") for m in order}
    rng = random.Random(2024)
    samples = max(RANK_SAMPLES, 2 * len(order))
    pts = [[rng.uniform(-2.0, 2.0) for _ in vars_] for _ in range(samples)]
    A = {m: np.array([np.array(fns[m](*p), dtype=float).ravel() for p in pts]).ravel()
         for m in order}
    base: list = []
    merged: list = []
    for m in order:
        cand = base + [m]
        M = np.column_stack([A[b] for b in cand])
        scale = max(1.0, float(np.max(np.abs(M))))
        s = np.linalg.svd(M, compute_uv=False)
        if s[-1] > RANK_TOL * scale * len(cand):
            base.append(m)
            merged.append([(sp.Integer(1), m)])
            continue
        # dependent: m's column = Σ c_j (base column j), exact rational c_j
        B = np.column_stack([A[b] for b in base])
        c, *_ = np.linalg.lstsq(B, A[m], rcond=None)
        coeffs = [sp.nsimplify(float(x), rational=True, tolerance=1e-10) for x in c]
        ok = all(sp.expand(cols[m][k] - sp.Add(*[cj * cols[b][k]
                                                 for cj, b in zip(coeffs, base)])) == 0
                 for k in range(mech.n))
        if not ok:
            # not provably dependent: keep it as its own column
            base.append(m)
            merged.append([(sp.Integer(1), m)])
            continue
        for j, cj in enumerate(coeffs):
            if cj != 0:
                merged[j].append((cj, m))
    return base, merged
