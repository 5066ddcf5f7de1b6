"""Matrix helpers shared by the linear-algebra designs (docs/theory.md §4–6).

* the weighting matrices ``Q`` and ``R`` of the typed options, with checks;
* exact definiteness tests on rational matrices (LDLᵀ pivots = Sylvester's
  criterion, principal minors for semidefiniteness);
* the Lyapunov equation ``AᵀP + PA = −Q`` and the Riccati equation
  ``AᵀP + PA − PBR⁻¹BᵀP + Q = 0`` (SciPy, in floating point) with the
  Hurwitz / stabilisability checks that make them solvable, and clear errors;
* the bridge between the floating-point results and the exact proofs: every
  float enters the design as ``sp.Float(repr(value))`` and the proofs read it as
  the rational it prints as (:func:`exact_matrix`).

References
----------
B. D. O. Anderson, J. B. Moore, *Optimal Control: Linear Quadratic Methods*, 1990.
"""
from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations
from typing import Optional

import numpy as np
import sympy as sp

from ..errors import InternalError
from ..plant.model import Plant
from ..plant.model import design_error as _err
from ..plant.options import Numbers

# -- floats <-> exact ---------------------------------------------------------------------
SIGNIFICANT_DIGITS = 14


def float_entry(value: float) -> sp.Float:
    """A computed float as it will be emitted and proven.

    The value is rounded to 14 significant digits, then emitted with full
    ``repr`` precision; the proofs read it as the decimal rational it prints as.
    With at most 14 digits, doubling is exact in decimal too (repr(2p) denotes
    exactly 2·repr(p): 15-digit decimals are distinct doubles), so the
    off-diagonal terms 2·P_ij x_i x_j of xᵀPx denote exactly what the
    certificates (computed from the rational P) assume.
    """
    value = float(f"{float(value):.{SIGNIFICANT_DIGITS}g}")
    if value == 0.0:
        return sp.Integer(0)
    return sp.Float(repr(value), 20)


def float_matrix(M) -> sp.Matrix:
    M = np.asarray(M, dtype=float)
    return sp.Matrix(M.shape[0], M.shape[1], [float_entry(v) for v in M.ravel()])


def exact_matrix(M: sp.Matrix) -> sp.Matrix:
    """Each Float replaced by the rational its repr prints as (as in the proofs)."""
    def conv(e):
        e = sp.sympify(e)
        floats = e.atoms(sp.Float)
        return e.xreplace({f: sp.Rational(repr(float(f))) for f in floats}) if floats else e
    return M.applyfunc(conv)


def to_numpy(M: sp.Matrix) -> np.ndarray:
    return np.array([[float(v) for v in row] for row in M.tolist()], dtype=float)


# -- exact definiteness -------------------------------------------------------------------
def ldl_pivots(M: sp.Matrix):
    """The pivots of the symmetric Gaussian elimination of a rational matrix.

    All pivots > 0 ⇔ M ≻ 0 (the pivots are ratios of consecutive leading
    principal minors: Sylvester's criterion). Returns None as soon as a pivot is
    ≤ 0 (then M is not positive definite).
    """
    A = sp.Matrix(M)
    n = A.rows
    pivots = []
    for k in range(n):
        p = A[k, k]
        if not p > 0:
            return None
        pivots.append(p)
        for i in range(k + 1, n):
            if A[i, k] != 0:
                f = A[i, k] / p
                for j in range(k, n):
                    A[i, j] -= f * A[k, j]
    return pivots


def is_positive_definite(M: sp.Matrix) -> bool:
    """Exact test on a symmetric rational matrix."""
    return M == M.T and ldl_pivots(M) is not None


def is_positive_semidefinite(M: sp.Matrix) -> bool:
    """Exact test: every principal minor ≥ 0 (fine for the small matrices of plant files)."""
    if M != M.T:
        return False
    n = M.rows
    if n > 10:                      # 2^n minors: fall back to a nudged LDL test
        return is_positive_definite(M + sp.eye(n) * sp.Rational(1, 10 ** 30))
    for k in range(1, n + 1):
        for idx in combinations(range(n), k):
            if M.extract(list(idx), list(idx)).det() < 0:
                return False
    return True


# -- Q and R from the options -------------------------------------------------------------
def weight_matrix(spec: Optional[Numbers], size: int, *, definite: str, default=1,
                  what: str = "state") -> sp.Matrix:
    """The matrix of a ``Q`` / ``R`` option: a scalar (·I), a list (a diagonal) or rows.

    ``spec`` None (not given) gives ``default``·I. ``definite`` is ``"pd"``
    (positive definite) or ``"psd"`` (semidefinite); ``what`` names one row
    ("state", "input"). Symmetry and definiteness are checked exactly; errors
    point at the option's key.
    """
    if spec is None:
        return sp.eye(size) * sp.nsimplify(default)
    key = spec.key.rsplit(".", 1)[1]
    if spec.form == "scalar":
        M = sp.eye(size) * spec.value
    elif spec.form == "list":
        if len(spec.value) != size:
            raise spec.error(f"{key} needs {size} diagonal entries (one per {what}), got "
                             f"{len(spec.value)}")
        M = sp.diag(*spec.value)
    else:
        if len(spec.value) != size or any(len(r) != size for r in spec.value):
            raise spec.error(f"{key} must be a {size}x{size} matrix (a list of {size} rows "
                             f"of {size} numbers), a list of {size} diagonal entries, or a scalar")
        M = sp.Matrix(spec.value)
    if M != M.T:
        i, j = next((i, j) for i in range(size) for j in range(size) if M[i, j] != M[j, i])
        raise spec.error(f"{key} must be symmetric: entry ({i + 1},{j + 1}) = {M[i, j]} but "
                         f"({j + 1},{i + 1}) = {M[j, i]}")
    if definite == "pd" and not is_positive_definite(M):
        raise spec.error(f"{key} must be positive definite; its eigenvalues are "
                         f"{_eigs_text(M)}")
    if definite == "psd" and not is_positive_semidefinite(M):
        raise spec.error(f"{key} must be positive semidefinite; its eigenvalues are "
                         f"{_eigs_text(M)}")
    return M


def _eigs_text(M: sp.Matrix) -> str:
    ev = np.linalg.eigvalsh(to_numpy(M))
    return "[" + ", ".join(f"{v:.4g}" for v in ev) + "]"


# -- linear-system properties ---------------------------------------------------------------
def hurwitz_margin(A) -> float:
    """max Re λ(A) (negative ⇔ Hurwitz)."""
    A = to_numpy(A) if isinstance(A, sp.MatrixBase) else np.asarray(A, dtype=float)
    return float(np.max(np.linalg.eigvals(A).real)) if A.size else -np.inf


def _eig_list(A) -> str:
    ev = np.linalg.eigvals(np.asarray(A, dtype=float))
    ev = sorted(ev, key=lambda z: (z.real, z.imag))
    return ", ".join(f"{z.real:.4g}" if abs(z.imag) < 1e-12 else f"{z.real:.4g}{z.imag:+.4g}j"
                     for z in ev)


def uncontrollable_modes(A: sp.Matrix, B: sp.Matrix):
    """Eigenvalues of A on the quotient by the controllable subspace (exact basis).

    Returns ``(rank, modes)``: the rank of [B AB … A^{n−1}B] (exact, rationals)
    and the eigenvalues (NumPy) of the uncontrollable part (empty if controllable).
    """
    n = A.rows
    blocks, Ak = [], B
    for _ in range(n):
        blocks.append(Ak)
        Ak = A * Ak
    C = sp.Matrix.hstack(*blocks)
    basis = C.columnspace()
    r = len(basis)
    if r == n:
        return r, np.array([])
    # complete the basis with unit vectors, then A in the new coordinates
    cols = list(basis)
    for k in range(n):
        e = sp.zeros(n, 1)
        e[k] = 1
        if sp.Matrix.hstack(*(cols + [e])).rank() > len(cols):
            cols.append(e)
        if len(cols) == n:
            break
    T = sp.Matrix.hstack(*cols)
    At = T.inv() * A * T
    Auu = At[r:, r:]
    return r, np.linalg.eigvals(to_numpy(Auu))


def check_stabilisable(plant: Plant, key: str, A: sp.Matrix, B: sp.Matrix, what: str):
    """Refuse (A, B) with an uncontrollable mode in the closed right half plane."""
    r, modes = uncontrollable_modes(A, B)
    bad = [z for z in modes if z.real >= -1e-9]
    if bad:
        txt = ", ".join(f"{z.real:.4g}" if abs(z.imag) < 1e-12 else f"{z.real:.4g}{z.imag:+.4g}j"
                        for z in bad)
        raise _err(plant, key, f"{what} is not stabilisable: rank [B AB ...] = {r} < {A.rows}, "
                               f"and the uncontrollable mode(s) λ = {txt} are not in the open left "
                               "half plane, so no state feedback stabilises it")
    return r


# -- the matrix equations --------------------------------------------------------------------
def solve_lyapunov(plant: Plant, key: str, A: sp.Matrix, Q: sp.Matrix, what: str) -> np.ndarray:
    """P = Pᵀ with AᵀP + PA = −Q (floats), after checking that A is Hurwitz."""
    from scipy.linalg import solve_continuous_lyapunov
    An = to_numpy(A)
    m = hurwitz_margin(An)
    if not m < 0:
        raise _err(plant, key, f"{what} is not Hurwitz (eigenvalues {_eig_list(An)}), so the "
                               "Lyapunov equation AᵀP + PA = −Q has no positive definite solution")
    P = solve_continuous_lyapunov(An.T, -to_numpy(Q))
    return (P + P.T) / 2


@dataclass(frozen=True)
class LQRSolution:
    """u = −Kx, V = xᵀPx, with the exact closed-loop certificate.

    ``P``, ``K`` are the emitted (rounded) Floats; ``M`` = −(P A_cl + A_clᵀ P)
    is computed exactly from them (A_cl = A − BK), so that
    ``d/dt xᵀPx = −xᵀMx`` holds exactly for the emitted numbers;
    ``residual`` = ‖M − (Q + PBR⁻¹BᵀP)‖ measures the rounding.
    """

    P: sp.Matrix
    K: sp.Matrix
    M: sp.Matrix
    residual: float
    pivots_P: tuple
    pivots_M: tuple
    closed_loop_eigs: tuple


def solve_lqr(plant: Plant, key: str, A: sp.Matrix, B: sp.Matrix, Q: sp.Matrix, R: sp.Matrix,
              what: str) -> LQRSolution:
    """The stabilising solution of the Riccati equation, with exact checks.

    Raises
    ------
    DesignError
        If (A, B) is not stabilisable, (Q, A) not detectable, or the rounded
        solution fails the exact test P ≻ 0, M ≻ 0.
    """
    from scipy.linalg import solve_continuous_are
    check_stabilisable(plant, key, A, B, what)
    if not is_positive_definite(Q):
        # semidefinite Q: the Riccati solution stabilises iff (Q, A) is detectable
        r, modes = uncontrollable_modes(A.T, Q)
        bad = [z for z in modes if z.real >= -1e-9]
        if bad:
            raise _err(plant, "design.Q", f"with this semidefinite Q the mode(s) "
                                          f"{', '.join(f'{z.real:.4g}' for z in bad)} of {what} "
                                          "are not seen by Q ((Q, A) not detectable); make Q "
                                          "positive definite")
    An, Bn, Qn, Rn = (to_numpy(M) for M in (A, B, Q, R))
    try:
        Pn = solve_continuous_are(An, Bn, Qn, Rn)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise _err(plant, key, f"the Riccati equation for {what} has no stabilising solution "
                               f"({exc})") from None
    Pn = (Pn + Pn.T) / 2
    Kn = np.linalg.solve(Rn, Bn.T @ Pn)
    P = float_matrix(Pn)
    K = float_matrix(Kn)
    Pe, Ke = exact_matrix(P), exact_matrix(K)
    Acl = A - B * Ke
    M = -(Pe * Acl + Acl.T * Pe)
    M = (M + M.T) / 2          # already symmetric; this only normalises the representation
    pP = ldl_pivots(Pe)
    pM = ldl_pivots(M)
    if pP is None or pM is None:
        which = "P" if pP is None else "M = −(P A_cl + A_clᵀ P)"
        raise _err(plant, "design.Q", f"the rounded Riccati solution fails the exact test "
                                      f"{which} ≻ 0 (Q may be too close to singular)")
    ideal = Q + Pe * B * R.inv() * B.T * Pe
    residual = float(max(abs(v) for v in (M - ideal)))
    eigs = tuple(np.linalg.eigvals(to_numpy(A) - to_numpy(B) @ Kn))
    return LQRSolution(P, K, M, residual, tuple(pP), tuple(pM), eigs)


def quadratic_form(vec, M: sp.Matrix) -> sp.Expr:
    """vᵀ M v for a symmetric M, summed once per pair (2 M_ij v_i v_j for i < j)."""
    v = list(vec)
    n = len(v)
    terms = []
    for i in range(n):
        if M[i, i] != 0:
            terms.append(M[i, i] * v[i] ** 2)
        for j in range(i + 1, n):
            if M[i, j] != 0:
                terms.append(2 * M[i, j] * v[i] * v[j])
    return sp.Add(*terms)


def eig_bounds(M: sp.Matrix):
    """Rational bounds lo ≤ λ_min(M), hi ≥ λ_max(M) for a rational symmetric M ≻ 0, proven exactly.

    ``M − lo·I ⪰ 0`` and ``hi·I − M ⪰ 0`` are checked with the exact LDL test.
    """
    ev = np.linalg.eigvalsh(to_numpy(M))
    n = M.rows
    lo = sp.nsimplify(float(ev[0]) * (1 - 1e-6), rational=True, tolerance=1e-12 * abs(ev[0]))
    hi = sp.nsimplify(float(ev[-1]) * (1 + 1e-6), rational=True, tolerance=1e-12 * abs(ev[-1]))
    lo = sp.Rational(lo).limit_denominator(10 ** 12)
    hi = sp.Rational(hi).limit_denominator(10 ** 12)
    for _ in range(60):
        if lo > 0 and ldl_pivots(M - lo * sp.eye(n)) is not None:
            break
        lo = lo / 2
    else:  # pragma: no cover - M ≻ 0 guarantees a small enough lo
        raise InternalError("no eigenvalue lower bound for a matrix proven positive definite")
    for _ in range(60):
        if ldl_pivots(hi * sp.eye(n) - M) is not None:
            break
        hi = hi * 2
    return lo, hi
