"""Lyapunov redesign with several inputs (docs/theory.md §5, §13): adaptive and robust.

Adaptive. Plant x' = f(x) + G(x)[u + Ω(x)θ] with G an n×m matrix and θ the unknown parameters:
each column ∂x'/∂θ_l of the dynamics must be G(x) ω_l(x) for some ω_l(x) ∈ R^m (found by
solving G ω_l = ∂x'/∂θ_l exactly; a column outside the range of G is refused as unmatched).
The nominal law comes from the file (``nominal: {control: [u0_1, …, u0_m], lyapunov: V0}``,
checked as for one input) or is u_0 = −Kx with V_0 = xᵀPx from LQR on the linearisation; with
the row w = ∂V_0/∂x G (= L_GV_0, one entry per input)

    u = u_0 − Ωθ̂,   θ̂' = Γ Ωᵀ wᵀ,   V = V_0 + ½θ̃ᵀΓ⁻¹θ̃,   V' = ∂V_0/∂x (f + G u_0),

since V_0' = ∂V_0/∂x (f + G u_0) + w Ω θ̃ and the update cancels w Ω θ̃ exactly.

Robust. Plant x' = f(x) + G(x)[u + δ(x, t)], δ ∈ R^m unknown with |δ| ≤ Δ(x) (the
Euclidean norm), every parameter known, u_0 and V_0 as above. With
w = Gᵀ∇V_0 ∈ R^m, W = ∂V_0/∂x (f + G u_0) and u = u_0 + u_r,

    V_0' = W + wᵀu_r + wᵀδ,   wᵀδ ≤ |w||δ| ≤ Δ|w|   (Cauchy–Schwarz, then the bound).

* ``mode: sign`` — u_r = −Δ w/|w| (u_r = 0 at w = 0): wᵀu_r = −Δ|w|, so V_0' ≤ W. The
  law is discontinuous on the set w = 0.
* ``mode: saturation`` — u_r = −Δ w / max(|w|, ε) (the unit vector outside the boundary
  layer |w| < ε, −Δw/ε inside): wᵀu_r + Δ|w| is 0 outside and Δ|w|(1 − |w|/ε) ≤ Δε/4
  inside, so V_0' ≤ W + Δε/4. With V_0 = xᵀPx, W = −xᵀMx and a constant Δ, V_0 ends in
  {V_0 ≤ λ_max(P) Δε / (4 λ_min(M))}.

The claim's two slack terms are wᵀu_r + Δ|w| − (0 or Δε/4) ≤ 0 (proven, no assumption)
and wᵀδ − Δ|w| ≤ 0 (proven given |δ| ≤ Δ: reported *assumed*).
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
from .result import Assumption, Claim, Design, Slack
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
    """Lyapunov redesign for m > 1 inputs, adaptive or robust (see the module docstring)."""
    unc = options.uncertainty
    if options.nominal is not None:
        options.nominal.controls(len(plant.inputs))      # the count, before any long work
    if unc.kind != "adaptive":
        return robust(plant, options)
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
    G = Graph(list(x))
    V0, u0, w, W, source = _nominal(plant, options, f, Gx, G)
    om = sp.Matrix(m, p, lambda j, q: G.define(f"omega_{u[j].name}" +
                                                 (f"_{theta[q].name}" if p > 1 else ""),
                                                 Omega[j, q]))
    Gamma, gains, gsubs = matrix_gain(options.gains, "gamma", p, DEFAULT_GAMMA)
    th_hat = tuple(sp.Symbol(f"{t.name}_hat", real=True) for t in theta)
    TH = sp.Matrix(th_hat)
    control = tuple(u0[j] - (om.row(j) * TH)[0] for j in range(m))
    err = sp.Matrix(theta) - TH
    V = V0 + sp.Rational(1, 2) * (err.T * Gamma.inv() * err)[0]
    # θ̂' = ΓΩᵀwᵀ, or its σ/e1/projection modification with the single-input claim (§10)
    from . import adaptation as ad
    from .redesign import _robust
    xi0 = tuple(q.nominal for q in plant.unknown_parameters)
    est = ad.Estimate(th_hat, tuple(theta), xi0, Gamma, om.T * sp.Matrix(w),
                      law=Gamma * om.T * sp.Matrix(w))
    notes = []
    xi_dot, claim, bound, extra = _robust(plant, options.adaptation, est, G, x, V0, W, V, gsubs,
                                          notes)
    claim = Claim(claim.V_dot, claim.text.replace("g u0", "G u0"), slack=claim.slack,
                  assumptions=tuple(a for a in claim.assumptions if not str(a).startswith("δ ="))
                  + ("δ = Ω(x)θ matched: G ω_l = ∂x'/∂θ_l solved exactly",),
                  proof_subs=gsubs, invariants=claim.invariants)
    gains = list(gains) + list(extra)
    summary = source + ("δ = Ω(x)θ with Ω = " + str(Omega.tolist()),) + tuple(notes)
    return Design(
        method="lyapunov_redesign", plant=plant, states=x, inputs=u,
        controller_states=th_hat, xi0=xi0,
        reference=(), reference_rates=(), parameters=theta, gains=tuple(gains), graph=G,
        control=control, xi_dot=xi_dot, lyapunov=V, claim=claim, plant_rhs=plant.dynamics,
        quantities={"u0": tuple(u0), "LgV0": tuple(w), "V0": (V0,), "omega": tuple(om)},
        summary=summary, ultimate_bound=bound, rate_check=bound is None and bool(extra))


def _nominal(plant: Plant, options: RedesignOptions, f, Gx, G: Graph):
    """(V_0, u_0, w = Gᵀ∇V_0, W = ∂V_0/∂x (f + G u_0), summary lines): the file's
    ``nominal: {control: [u0_1, …, u0_m], lyapunov: V0}`` (checked as for one input:
    V_0(0) = 0, V_0 > 0 and W < 0 at the sample points, else refused at the key), or
    u_0 = −Kx, V_0 = xᵀPx from LQR on the linearisation. u_0 and w are intermediates."""
    x, u = plant.states, plant.inputs
    nominal = options.nominal
    if nominal is None:
        sol, A, B = lqr_on_linearisation(plant, options, f, Gx, method="lyapunov_redesign")
        V0, K = quadratic_form(x, sol.P), sol.K
        laws = [-(K.row(j) * sp.Matrix(x))[0] for j in range(len(u))]
        source = ("nominal u0 = -Kx, V0 = xᵀPx from LQR on the linearisation",) + \
            tuple(lqr_summary(sol))
    else:
        from .redesign import check_nominal
        laws, V0 = list(nominal.controls(len(u))), nominal.lyapunov
        check_nominal(plant, nominal, f, Gx, tuple(laws))
        source = ("nominal u0 and V0 from the plant file",)
    u0 = [G.define(f"u0_{uj.name}", e, keep=True) for uj, e in zip(u, laws)]
    grad = sp.Matrix([[sp.diff(V0, s) for s in x]])
    w = [G.define(f"LgV0_{uj.name}", (grad * Gx.col(j))[0], keep=True) for j, uj in enumerate(u)]
    W = (grad * (sp.Matrix(f) + Gx * sp.Matrix(u0)))[0]
    return V0, u0, w, W, source


def _refuse_unmatched_disturbance(plant: Plant, Gx) -> None:
    """A per-state ``simulation.disturbance`` in a state no input reaches is not matched."""
    sim = plant.simulation
    if sim is None or not isinstance(sim.disturbance, dict):
        return
    for i, xi in enumerate(plant.states):
        term = sim.disturbance.get(xi, 0)
        if term != 0 and all(v == 0 for v in Gx.row(i)):
            raise _err(plant, f"simulation.disturbance.{xi.name}",
                       f"the disturbance {term} in {xi.name}' is not matched: no input enters "
                       f"{xi.name}', so it is not G(x)δ; the robust redesign's claim covers a "
                       "matched δ(x, t) ∈ R^m (one expression, or a list with one per input)")


def robust(plant: Plant, options: RedesignOptions) -> Design:
    """Robust Lyapunov redesign, m > 1 inputs, ``mode: sign`` or ``saturation`` (module
    docstring): u = u_0 − Δ w/|w| or u_0 − Δ w/max(|w|, ε), |δ| ≤ Δ(x) Euclidean."""
    from . import redesign as single
    from .lyap import exact_matrix
    unc = options.uncertainty
    mode, eps = unc.mode, unc.epsilon
    x, u = plant.states, plant.inputs
    m = len(u)
    if plant.unknowns:
        th = plant.unknowns[0]
        raise _err(plant, f"parameters.{th.name}",
                   f"parameter {th.name} is unknown; with uncertainty: {{bound: ...}} the "
                   "uncertainty is the matched signal δ(x, t) ∈ R^m (simulation.disturbance), "
                   "so every parameter must be known; use uncertainty: adaptive for unknown "
                   "parameters")
    ca = control_affine(plant, method="lyapunov_redesign")
    f, Gx = ca.f, ca.G
    _refuse_unmatched_disturbance(plant, Gx)
    bound = single.robust_bound(plant, unc)
    G = Graph(list(x))
    V0, u0, w, W, source = _nominal(plant, options, f, Gx, G)
    deltas = tuple(sp.Symbol(single.fresh_name(plant, f"delta_{uj.name}"), real=True)
                   for uj in u)
    plant_rhs = tuple(e.xreplace({uj: uj + d for uj, d in zip(u, deltas)})
                      for e in plant.dynamics)
    Delta = G.define("Delta", bound, keep=not bound.is_Atom)
    norm = G.define("LgV0_norm", sp.sqrt(sp.Add(*[wj ** 2 for wj in w])), keep=True)
    if mode == "sign":
        # 1/|w|, and 0 at w = 0: one guarded division and one test shared by the m inputs
        # (a Piecewise per input is as safe, the lowering keeps each division in its
        # branch, but emits one more operation and m tests)
        inv = G.define("LgV0_inv_norm", sp.Piecewise((1 / norm, norm > 0), (sp.Integer(0), True)))
        u_r = [G.define(f"u_r_{uj.name}", -Delta * wj * inv) for uj, wj in zip(u, w)]
        extra, V_dot = sp.Integer(0), W
        text = ("V' ≤ ∂V0/∂x (f + G u0)  (V is V0; robust redesign, sign mode, u_r = −Δ w/|w|, "
                "u_r = 0 at w = 0: discontinuous at w = Gᵀ∇V0 = 0)")
        why1 = "wᵀu_r = −Δ|w| (w ≠ 0: −Δ|w|²/|w|; w = 0: 0)"
    else:
        u_r = [G.define(f"u_r_{uj.name}", -Delta * wj / sp.Max(norm, eps)) for uj, wj in zip(u, w)]
        extra = Delta * eps / 4
        V_dot = W + extra
        text = (f"V' ≤ ∂V0/∂x (f + G u0) + Δε/4  (V is V0, ε: {eps}; robust redesign, saturation "
                "mode with boundary layer |w| < ε, u_r = −Δ w/max(|w|, ε): ultimately bounded)")
        why1 = ("wᵀu_r + Δ|w| = 0 for |w| ≥ ε and Δ|w|(1 − |w|/ε) ≤ Δε/4 for |w| < ε "
                "(maximum at |w| = ε/2)")
    control = tuple(a + b for a, b in zip(u0, u_r))
    names = ", ".join(d.name for d in deltas)
    bounded = Assumption(f"|δ(x, t)| ≤ Δ(x) with |δ| the Euclidean norm of δ = ({names})",
                         bound=(deltas, Delta))
    wu = sp.Add(*[wj * r for wj, r in zip(w, u_r)])
    wd = sp.Add(*[wj * d for wj, d in zip(w, deltas)])
    claim = Claim(V_dot, text, slack=(
        Slack(wu + Delta * norm - extra, why1),
        Slack(wd - Delta * norm, "Cauchy–Schwarz wᵀδ ≤ |w||δ|, and |δ| ≤ Δ(x) (Euclidean)",
              given=(bounded,))),
        assumptions=(bounded,))
    summary = list(source)
    summary.append(f"robust redesign, mode {mode}, {m} inputs; δ ∈ R^{m} enters as the symbols "
                   f"{names} (simulation.disturbance gives δ(x, t): one expression on every "
                   "input, or a list with one per input); |δ| ≤ Δ(x) in the Euclidean norm")
    ultimate, discontinuous = None, mode == "sign"
    if mode == "saturation":
        Dv = exact_matrix(sp.Matrix([bound]))[0]
        ub = single.ultimate_level(x, V0, G.inline([W])[0], Dv * eps / 4) \
            if Dv.is_number else None
        if ub is not None:
            ultimate, lo_M, hi_P = ub
            summary.append(f"ultimately bounded: W = -xᵀMx, λ_min(M) ≥ {float(lo_M):.6g}, "
                           f"λ_max(P) ≤ {float(hi_P):.6g} (exact LDLᵀ); V0' < 0 outside "
                           f"|x|² ≤ Δε/(4λ_min(M)), which lies in V0 ≤ {float(ultimate):.6g}")
        elif not Dv.is_number:
            summary.append("ultimate bound not computed: Δ depends on x (V0' ≤ W + Δ(x)ε/4)")
        else:
            summary.append("ultimate bound not computed: V0 or the nominal derivative is not a "
                           "quadratic form")
    return Design(
        method="lyapunov_redesign", plant=plant, states=x, inputs=u, controller_states=(),
        xi0=(), reference=(), reference_rates=(), parameters=(), gains=(), graph=G,
        control=control, xi_dot=(), lyapunov=V0, claim=claim, plant_rhs=plant_rhs,
        quantities={"u0": tuple(u0), "LgV0": tuple(w), "V0": (V0,), "Delta": (Delta,),
                    "LgV0_norm": (norm,), "u_r": tuple(u_r), "g": tuple(Gx), "f": tuple(f)},
        summary=tuple(summary), uncertain=deltas, discontinuous=discontinuous,
        ultimate_bound=ultimate)
