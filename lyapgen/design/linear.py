"""Linear-quadratic regulator with an exact Lyapunov certificate (docs/theory.md §6) — ``lqr``.

For x' = Ax + Bu the Riccati equation AᵀP + PA − PBR⁻¹BᵀP + Q = 0 (SciPy's
``solve_continuous_are``) gives u = −Kx, K = R⁻¹BᵀP and V = xᵀPx with
V' = −xᵀ(Q + PBR⁻¹BᵀP)x (eq. 13–16).

P and K are floating-point numbers and are emitted with full ``repr``
precision. The claim is stated for exactly those numbers: with A_cl = A − BK
and M = −(P A_cl + A_clᵀ P) computed in rationals from the rounded P and K,
V' = −xᵀMx holds identically, and M ≻ 0, P ≻ 0 are proven by exact LDLᵀ
(Sylvester's criterion). ‖M − (Q + PBR⁻¹BᵀP)‖ is the rounding error.

References
----------
B. D. O. Anderson, J. B. Moore, *Optimal Control: Linear Quadratic Methods*, 1990.
"""
from __future__ import annotations

import sympy as sp

from ..plant.model import Plant
from ..plant.options import LqrOptions
from .graph import Graph
from .lyap import LQRSolution, quadratic_form, solve_lqr, weight_matrix
from .result import Claim, Design
from .structure_matched import linear_system


def lqr_weights(options: LqrOptions, n: int, m: int):
    """``design.Q`` (n×n, ⪰ 0, default I) and ``design.R`` (m×m, ≻ 0, default I)."""
    Q = weight_matrix(options.Q, n, definite="psd")
    R = weight_matrix(options.R, m, definite="pd", what="input")
    return Q, R


def lqr_summary(sol: LQRSolution) -> tuple:
    fmt = lambda M: "[" + "; ".join(", ".join(f"{float(v):.6g}" for v in M.row(i))  # noqa: E731
                                    for i in range(M.rows)) + "]"
    eigs = ", ".join(f"{z.real:.4g}" if abs(z.imag) < 1e-12 else f"{z.real:.4g}{z.imag:+.4g}j"
                     for z in sol.closed_loop_eigs)
    return (f"K = {fmt(sol.K)}", f"P = {fmt(sol.P)}",
            f"closed-loop eigenvalues: {eigs}",
            f"exact: P ≻ 0 and M = −(P A_cl + A_clᵀP) ≻ 0 (LDLᵀ pivots of the rationals the "
            f"printed floats denote are all > 0); ‖M − (Q + PBR⁻¹BᵀP)‖_max = {sol.residual:.2e}")


def lqr(plant: Plant, options: LqrOptions) -> Design:
    """LQR for a linear plant, with V = xᵀPx and the exact V' (docs/theory.md §6, eq. 13–16).

    Parameters
    ----------
    plant : Plant
        x' = Ax + Bu, all parameters known.
    options : LqrOptions
        ``Q`` (⪰ 0, (Q, A) detectable; default I) and ``R`` (≻ 0; default I):
        a scalar, a diagonal list or a list of rows.

    Returns
    -------
    Design
        u = −Kx, V = xᵀPx, claim V' = −xᵀMx with M ≻ 0 proven exactly.

    Raises
    ------
    DesignError
        A nonlinear term, an unknown parameter, an unstabilisable (A, B), Q
        not ⪰ 0 or R not ≻ 0, or a tracking output (``lqr`` regulates x to 0).
    """
    if plant.output is not None:
        raise plant.error("output", "method lqr regulates x to 0; remove 'output' (or use mrac "
                                    "to follow a reference model)")
    options.refuse("cancellation")
    x, u = plant.states, plant.inputs
    A, B = linear_system(plant, method="lqr")
    Q, R = lqr_weights(options, len(x), len(u))
    sol = solve_lqr(plant, "dynamics", A, B, Q, R, "the plant (A, B)")
    X = sp.Matrix(x)
    control = tuple(-(sol.K * X)[j] for j in range(len(u)))
    V = quadratic_form(x, sol.P)
    V_dot = -quadratic_form(x, sol.M)
    claim = Claim(V_dot, "V' = -xᵀMx, M = -(P A_cl + A_clᵀ P) ≻ 0 (exact, from the emitted P, K)",
                  assumptions=("P ≻ 0 and M ≻ 0: exact LDLᵀ on the rationals the emitted floats "
                               "denote",))
    return Design(
        method="lqr", plant=plant, states=x, inputs=u, controller_states=(), xi0=(),
        reference=(), reference_rates=(), parameters=(), gains=(), graph=Graph(list(x)),
        control=control, xi_dot=(), lyapunov=V, claim=claim, plant_rhs=plant.dynamics,
        quantities=dict(K=tuple(sol.K), P=tuple(sol.P), M=tuple(sol.M), A=tuple(A), B=tuple(B)),
        summary=lqr_summary(sol))


def lqr_on_linearisation(plant: Plant, options: LqrOptions, f: tuple, G: sp.Matrix, *,
                         method: str):
    """LQR on the linearisation x' = Ax + Bu of x' = f(x) + G(x)u at 0.

    Returns ``(solution, A, B)``; refuses (DesignError) a linearisation that is
    not stabilisable, with the uncontrollable modes in the message.
    """
    from .structure_matched import linearisation
    A, B = linearisation(plant, f, G, method=method)
    Q, R = lqr_weights(options, A.rows, B.cols)
    sol = solve_lqr(plant, "dynamics", A, B, Q, R, "the linearisation at x = 0")
    return sol, A, B
