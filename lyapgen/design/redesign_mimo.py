"""Adaptive Lyapunov redesign with several inputs (docs/theory.md §5, §13).

Plant x' = f(x) + G(x)[u + Ω(x)θ] with G an n×m matrix and θ the unknown parameters:
each column ∂x'/∂θ_l of the dynamics must be G(x) ω_l(x) for some ω_l(x) ∈ R^m (found by
solving G ω_l = ∂x'/∂θ_l exactly; a column outside the range of G is refused as unmatched).
The nominal law u_0 = −Kx with V_0 = xᵀPx comes from LQR on the linearisation; with the
row w = ∂V_0/∂x G (= L_GV_0, one entry per input)

    u = u_0 − Ωθ̂,   θ̂' = Γ Ωᵀ wᵀ,   V = V_0 + ½θ̃ᵀΓ⁻¹θ̃,   V' = ∂V_0/∂x (f + G u_0),

since V_0' = ∂V_0/∂x (f + G u_0) + w Ω θ̃ and the update cancels w Ω θ̃ exactly.
"""
from __future__ import annotations

import sympy as sp

from ..plant.model import Plant
from ..plant.model import design_error as _err
from ..plant.options import RedesignOptions
from .gains import matrix_gain
from .graph import Graph
from .linear import lqr_on_linearisation, lqr_summary
from .lyap import quadratic_form
from .result import Claim, Design
from .structure import check_linear_in
from .structure_matched import control_affine

DEFAULT_GAMMA = 1


def _key(x) -> str:
    return f"dynamics.{x.name}"


def matched_columns(plant: Plant, method: str):
    """(f, G, Ω): x' = f + G(u + Ωθ), Ω an m×p matrix, or raise naming the term."""
    x, u = plant.states, plant.inputs
    theta = plant.unknowns
    ca = control_affine(plant, method=method, allow_unknowns=True)
    G = ca.G
    for i, xi in enumerate(x):
        if any(G[i, j].has(t) for j in range(len(u)) for t in theta):
            raise _err(plant, _key(xi), f"an unknown parameter enters the input matrix in "
                                        f"{xi.name}' ({list(G.row(i))}); the matched form needs "
                                        f"a known g(x)")
        check_linear_in(plant, _key(xi), plant.dynamics[i], theta, f"{xi.name}'")
    zero = {t: sp.Integer(0) for t in theta}
    f = tuple(sp.expand(e.xreplace(zero)) for e in ca.f)
    cols = []
    for th in theta:
        d = sp.Matrix([sp.diff(e, th) for e in ca.f])
        if all(v == 0 for v in d):
            raise _err(plant, f"parameters.{th.name}",
                       f"parameter {th.name} does not appear in the dynamics")
        try:
            sol, params = G.gauss_jordan_solve(d)
        except ValueError:
            xi = next(s for s, v in zip(x, d) if v != 0)
            raise _err(plant, _key(xi), f"the uncertainty is not matched: the {th.name}-terms "
                                        f"{list(d)} are not G(x)·ω for any ω (G = "
                                        f"{G.tolist()}); lyapunov_redesign needs "
                                        "x' = f(x) + G(x)[u + Ω(x)θ]") from None
        sol = sol.xreplace({p: sp.Integer(0) for p in params})
        omega = [sp.cancel(v) for v in sol]
        if any(sp.cancel(v) != 0 for v in G * sp.Matrix(omega) - d):  # pragma: no cover
            raise _err(plant, "dynamics", f"internal: ω for {th.name} does not solve G ω = d")
        cols.append(omega)
    Omega = sp.Matrix(len(u), len(theta), lambda j, q: cols[q][j])
    return f, G, Omega


def multi_input(plant: Plant, options: RedesignOptions) -> Design:
    """Lyapunov redesign for m > 1 inputs: the adaptive mode (see the module docstring)."""
    unc = options.uncertainty
    if unc.kind != "adaptive":
        raise unc.error(f"uncertainty: {{bound: ...}} (robust redesign) takes one input in this "
                        f"version; this plant has {len(plant.inputs)} (use uncertainty: "
                        "adaptive for a matched Ω(x)θ)")
    if options.nominal is not None:
        raise options.nominal.error("a nominal law from the file is one expression: with "
                                    f"{len(plant.inputs)} inputs omit 'nominal' (LQR on the "
                                    "linearisation gives u0 = -Kx, V0 = xᵀPx)")
    if plant.simulation is not None and plant.simulation.disturbance is not None:
        raise _err(plant, "simulation.disturbance",
                   "with uncertainty: adaptive the uncertainty is Ω(x)θ from the dynamics; "
                   "simulation.disturbance belongs to uncertainty: {bound: ...}")
    if not plant.unknowns:
        raise unc.error("uncertainty: adaptive estimates unknown parameters, but no parameter is "
                        "declared unknown")
    x, u, theta = plant.states, plant.inputs, plant.unknowns
    m, p = len(u), len(theta)
    f, Gx, Omega = matched_columns(plant, "lyapunov_redesign")
    sol, A, B = lqr_on_linearisation(plant, options, f, Gx, method="lyapunov_redesign")
    V0 = quadratic_form(x, sol.P)
    G = Graph(list(x))
    X = sp.Matrix(x)
    u0 = [G.define(f"u0_{uj.name}", -(sol.K.row(j) * X)[0], keep=True) for j, uj in enumerate(u)]
    grad = sp.Matrix([[sp.diff(V0, s) for s in x]])
    w = [G.define(f"LgV0_{uj.name}", (grad * Gx.col(j))[0], keep=True) for j, uj in enumerate(u)]
    om = sp.Matrix(m, p, lambda j, q: G.define(f"omega_{u[j].name}" +
                                                 (f"_{theta[q].name}" if p > 1 else ""),
                                                 Omega[j, q]))
    Gamma, gains, gsubs = matrix_gain(options.gains, "gamma", p, DEFAULT_GAMMA)
    th_hat = tuple(sp.Symbol(f"{t.name}_hat", real=True) for t in theta)
    TH = sp.Matrix(th_hat)
    control = tuple(u0[j] - (om.row(j) * TH)[0] for j in range(m))
    xi_dot = tuple(Gamma * om.T * sp.Matrix(w))
    err = sp.Matrix(theta) - TH
    V = V0 + sp.Rational(1, 2) * (err.T * Gamma.inv() * err)[0]
    W = (grad * (sp.Matrix(f) + Gx * sp.Matrix(u0)))[0]
    claim = Claim(W, "V' = ∂V0/∂x (f + G u0)  (the nominal derivative; θ̃ terms cancel)",
                  assumptions=("Γ = Γᵀ > 0", "δ = Ω(x)θ matched: G ω_l = ∂x'/∂θ_l solved "
                                             "exactly"),
                  proof_subs=gsubs)
    summary = ("nominal u0 = -Kx, V0 = xᵀPx from LQR on the linearisation",) + \
        lqr_summary(sol) + ("δ = Ω(x)θ with Ω = " + str(Omega.tolist()),)
    return Design(
        method="lyapunov_redesign", plant=plant, states=x, inputs=u,
        controller_states=th_hat, xi0=tuple(q.nominal for q in plant.unknown_parameters),
        reference=(), reference_rates=(), parameters=theta, gains=tuple(gains), graph=G,
        control=control, xi_dot=xi_dot, lyapunov=V, claim=claim, plant_rhs=plant.dynamics,
        quantities={"u0": tuple(u0), "LgV0": tuple(w), "V0": (V0,), "omega": tuple(om)},
        summary=summary)
