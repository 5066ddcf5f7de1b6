"""Robots driven by motors: backstepping through the motor currents (docs/theory.md §7).

With ``actuators`` each coordinate q_k is driven by a motor whose current i_k obeys

    L_k i_k' = −R_k i_k + v_k,        torque τ_k = K_t,k i_k,

so the plant D(q) q'' + C(q, q') q' + G(q) = K_t i with the voltages v as inputs is a
block strict-feedback plant of three blocks (q, q', i). A mechanical design (PD plus
gravity, Slotine–Li tracking) gives the desired torque τ_d(q, q', r), a function V_m
with ∂V_m/∂q' = D λ (λ = q' for PD, s for Slotine–Li) and, for τ = τ_d, V_m' = W_m.
With the desired current and its error

    i_d = K_t⁻¹ τ_d,      z = i − i_d,

the true torque is K_t i = τ_d + K_t z, so V_m' = W_m + λᵀ K_t z. The second step is

    V = V_m + ½ zᵀ L z,
    v = R i + L i_d' − K_tᵀ λ − K_z z,        V' = W_m − zᵀ K_z z,

where i_d' = ∂i_d/∂q q' + ∂i_d/∂q' q'' + ∂i_d/∂r r' is evaluated with the model's
acceleration q'' = D⁻¹(K_t i − C q' − G) (every parameter known): L z' = −R i + v − L i_d'
then leaves −K_tᵀλ − K_z z, whose first part cancels the cross term. The partial
derivatives are the graph's named quantities (:mod:`lyapgen.design.graph`) and D⁻¹ is
adj D / det D with det D named, so the law stays compact.

The proof keeps the model accelerations q''_k as opaque symbols (the plant's q'' is the
same quantity) and rewrites the currents by the identity K_t i = D q'' + C q' + G, a
change of coordinates (q, q', i) → (q, q', q'') that is one-to-one because D and K_t are
invertible; the residual is then a polynomial that expands to 0.

**Unknown parameters** (``robot_adaptive``). When they do not enter D (so C, from D, is
known too, and they enter only G, through the regressor), Yθ = D q_r'' + C q_r' + G with
Y = φ(q) the gravity regressor, and the plant's acceleration is affine in θ:

    q'' = D⁻¹(K_t i − C q' − G_0 − φθ) = q̂'' − w θ̃,    w = D⁻¹φ,  θ̃ = θ − θ̂,

with q̂'' the model's acceleration at the estimate. Then τ_d = Yθ̂ + Y_0 − K s,
i_d = K_t⁻¹ τ_d(q, q', r, θ̂), and i_d' = î_d' − M w θ̃ with M = ∂i_d/∂q' and î_d' the
derivative computed along q̂'' and the update law θ̂' (which the law evaluates). With one
estimate θ̂ and the tuning function

    τ = −Yᵀs + wᵀMᵀL z,     θ̂' = Γτ,     V = ½ sᵀDs + ½ zᵀLz + ½ θ̃ᵀΓ⁻¹θ̃,

the same voltage law v = R i + L î_d' − K_tᵀ s − K_z z gives V' = −sᵀKs − zᵀK_z z: the
θ̃ terms are −θ̃ᵀYᵀs (the mechanical step), +θ̃ᵀwᵀMᵀLz (the current step) and −θ̃ᵀΓ⁻¹θ̂',
and θ̂' = Γτ cancels both. A robust modification (σ, e1, projection) changes θ̂' and
leaves θ̃ᵀ(τ − Γ⁻¹θ̂'), which :func:`lyapgen.design.adaptation.modified_claim` bounds; the
law is never differentiated, so the Lipschitz forms serve. The proof keeps q̂'' as
symbols, rewrites the currents by K_t i = D q̂'' + C q' + Ĝ (Ĝ = G_0 + φθ̂, the definition
of q̂''), and the plant's q'' is q̂'' − wθ̃, with w = adj D·φ / det D: the residual is a
rational function whose numerator expands to 0 (D·adj D = det D·I).

Unknowns in D are refused: q'' = D(q, θ)⁻¹(…) is then a rational, not affine, function
of θ, so i_d' is not linear in θ and this step (one estimate entering linearly) cannot
cancel it; lyapgen derives no other design for that case. The motor constants
L, R, K_t are numbers in the plant file (never unknown).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Optional

import sympy as sp

from ..plant.model import Plant
from ..plant.model import design_error as _err
from .gains import matrix_gain
from .graph import Graph
from .result import ProofPlan

DEFAULT_KZ = 10


@dataclass(frozen=True)
class Motors:
    """The current step of an actuated robot design (see the module docstring)."""

    states: tuple            # (q, q', i)
    control: tuple           # the voltages v (graph symbols)
    V: sp.Expr               # ½ zᵀ L z, to add to V_m
    V_dot: sp.Expr           # −zᵀ K_z z, to add to W_m
    plant_rhs: tuple         # (q', q'' = D⁻¹(K_t i − C q' − G), (−R i + v)/L)
    plan: ProofPlan
    gains: tuple
    proof_subs: dict
    quantities: dict
    summary: tuple
    xi_dot: tuple = ()       # θ̂' (robot_adaptive), formed with the tuning function


def refuse_unused(plant: Plant, options) -> None:
    """``Kz`` is the current loop's gain: refused (at its key) without ``actuators``."""
    if not plant.actuators and "Kz" in options.gains:
        raise options.gains.get("Kz").error(
            "gain Kz is the gain of the motor-current loop; the plant has no 'actuators'")


def refuse_adaptive(plant: Plant) -> None:
    """robot_adaptive with actuators: refused, at ``actuators``, when an unknown parameter
    enters the inertia matrix D (module docstring)."""
    if not plant.actuators:
        return
    from .mechanics import mechanics
    D = mechanics(plant, check_definite=False).D
    inertial = sorted((s.name for s in plant.unknowns if D.has(s)))
    if inertial:
        raise _err(plant, "actuators", "robot_adaptive with actuators is not available when "
                   f"unknown parameters enter the inertia matrix: {', '.join(inertial)} "
                   f"{'enters' if len(inertial) == 1 else 'enter'} D, so q'' = "
                   "D(q, θ)⁻¹(K_t i − C q' − G) depends on them through D⁻¹, not linearly: the "
                   "derivative of the desired current i_d = K_t⁻¹(Y θ̂ − K s), which the "
                   "voltage law needs, is not linear in them, so the backstepping step with "
                   "one linearly entering estimate (the design for unknowns outside D) cannot "
                   "cancel it; "
                   "make the inertial parameters known (unknowns in the potential energy "
                   "only are estimated), use robot_tracking, or drop 'actuators' and "
                   "command the torques")


@dataclass(frozen=True)
class Adaptive:
    """The estimate of a robot_adaptive design through the motors (module docstring).

    ``phi`` is the n×p gravity regressor φ(q) (G = G_0 + φθ), ``hats`` the estimates θ̂,
    ``true`` the lumped parameters θ; ``law(tau_z)`` returns the update law θ̂' (a list,
    graph expressions) given the current step's part wᵀMᵀLz of the tuning function.
    """

    phi: sp.Matrix
    hats: tuple
    true: tuple
    law: Callable


def _ddot_name(q) -> str:
    return f"{q.name}_ddot"


def through_motors(plant: Plant, options, mech, graph: Graph, D: sp.Matrix, Cqd, G,
                   tau, lam, reference_rates: dict, adaptive: Optional[Adaptive] = None) -> Motors:
    """Backstep the desired torques ``tau`` through the motors (module docstring).

    ``D``, ``Cqd`` (C(q, q') q'), ``G`` are the graph's symbols of the mechanics (with
    ``adaptive``, ``G`` is the estimate Ĝ = G_0 + φθ̂); ``tau`` the desired torques; ``lam``
    λ with ∂V_m/∂q' = D λ; ``reference_rates`` maps each reference symbol to its time
    derivative. With ``adaptive`` the tuning function's current part wᵀMᵀLz is formed and
    ``adaptive.law`` gives θ̂', which i_d' then uses (``Motors.xi_dot``).
    """
    n = mech.n
    q, qd = mech.q, mech.qd
    act = plant.actuators
    cur = [a.current for a in act]
    L = [a.inductance for a in act]
    R = [a.resistance for a in act]
    Kt = [a.torque_constant for a in act]
    Kz, gz, sub_z = matrix_gain(options.gains, "Kz", n, DEFAULT_KZ)
    for c in cur:
        graph.add_base(c)
    # the model's acceleration: D q'' = K_t i − C q' − G, q'' = adj D (…) / det D
    b = [graph.define(f"b{k + 1}", Kt[k] * cur[k] - Cqd[k] - G[k]) for k in range(n)]
    if n == 1:
        qdd = [graph.define(_ddot_name(q[0]), b[0] / D[0, 0], keep=True)]
    else:
        det = graph.define("detD", D.det(method="berkowitz"), keep=True)
        adj = D.adjugate()
        qdd = [graph.define(_ddot_name(q[k]), sp.Add(*[adj[k, j] * b[j] for j in range(n)]) / det,
                            keep=True)
               for k in range(n)]
    i_d = [graph.define(f"i{k + 1}_des", tau[k] / Kt[k]) for k in range(n)]
    z = [graph.define(f"z{k + 1}", cur[k] - i_d[k]) for k in range(n)]
    rates = dict(zip(q, qd))
    rates.update(zip(qd, qdd))
    rates.update(reference_rates)
    accel = list(qdd)                 # the plant's q'' in the proof's coordinates
    xi_dot, tuning, w = (), (), ()
    if adaptive is not None:
        phi, p = adaptive.phi, adaptive.phi.shape[1]
        # w = D⁻¹φ: the plant's q'' = q̂'' − w θ̃
        if n == 1:
            W = sp.Matrix(1, p, lambda _, j: graph.define(f"w1_{j + 1}", phi[0, j] / D[0, 0]))
        else:
            AP = adj * phi
            W = sp.Matrix(n, p, lambda k, j: graph.define(f"w{k + 1}_{j + 1}", AP[k, j] / det))
        # ζ = Mᵀ L z with M = ∂i_d/∂q', and the tuning function's current part wᵀζ
        zeta = [graph.define(f"zeta{k + 1}", sp.Add(*[graph.diff(i_d[m], qd[k]) * L[m] * z[m]
                                                      for m in range(n)]))
                for k in range(n)]
        tuning = tuple(graph.define(f"tau_z{j + 1}", sp.Add(*[W[k, j] * zeta[k]
                                                              for k in range(n)]))
                       for j in range(p))
        xi_dot = tuple(adaptive.law(list(tuning)))
        rates.update(zip(adaptive.hats, xi_dot))
        err = sp.Matrix(adaptive.true) - sp.Matrix(adaptive.hats)
        accel = [qdd[k] - (W * err)[k] for k in range(n)]
        w = tuple(tuple(W.row(k)) for k in range(n))
    i_d_dot = []
    for k in range(n):
        deps = graph.deps(i_d[k])
        terms = [graph.diff(i_d[k], v) * r for v, r in rates.items() if v in deps]
        i_d_dot.append(graph.define(f"i{k + 1}_des_dot", sp.Add(*terms)))
    Z = sp.Matrix(z)
    KzZ = Kz * Z
    u = [graph.define(f"u{k + 1}", R[k] * cur[k] + L[k] * i_d_dot[k] - Kt[k] * lam[k] - KzZ[k])
         for k in range(n)]
    V = sp.Rational(1, 2) * sp.Add(*[L[k] * z[k] ** 2 for k in range(n)])
    V_dot = -(Z.T * Kz * Z)[0]
    volts = plant.inputs
    i_rate = [(-R[k] * cur[k] + volts[k]) / L[k] for k in range(n)]
    plan_rates = dict(zip(q, qd))
    plan_rates.update(zip(qd, accel))
    plan_rates.update(zip(cur, i_rate))
    # K_t i = D q'' + C q' + G: the currents in the coordinates (q, q', q'') (with an
    # estimate: q̂'' and Ĝ, the definition of q̂'')
    keep_qdd = set(qdd)
    subs_vals = graph.inline([(sp.Add(*[D[k, j] * qdd[j] for j in range(n)]) + Cqd[k] + G[k])
                              / Kt[k] for k in range(n)], keep=lambda s: s in keep_qdd)
    if adaptive is None:
        description = ("exact symbolic identity: the model accelerations q'' kept as symbols "
                       "(the plant's q'' is the same quantity), the currents rewritten by "
                       "K_t i = D q'' + C q' + G, then expanded")
    else:
        description = ("exact symbolic identity: the model accelerations q̂'' at the estimate "
                       "kept as symbols, the currents rewritten by K_t i = D q̂'' + C q' + Ĝ, "
                       "the plant's q'' = q̂'' − D⁻¹φθ̃ (D⁻¹ = adj D / det D), then expanded "
                       "over det D")
    plan = ProofPlan(rates=plan_rates, subs=dict(zip(cur, subs_vals)), keep=tuple(qdd),
                     keep_derivatives_of=(), description=description)
    # the plant from the mechanics alone (not from the law's graph), so that the proof's
    # check that its q'' is the plant's compares two independent derivations
    from .robot import _plant_rhs
    torques = [Kt[k] * cur[k] for k in range(n)]
    plant_rhs = tuple(_plant_rhs(mech, torques)) + tuple(i_rate)
    motors = ", ".join(f"{a.coordinate.name}: L = {a.inductance}, R = {a.resistance}, "
                       f"K_t = {a.torque_constant}" for a in act)
    if adaptive is None:
        along = "the model q'' = D⁻¹(K_t i - C q' - G)"
    else:
        along = ("the model q̂'' = D⁻¹(K_t i - C q' - Ĝ) at the estimate Ĝ = G_0 + φθ̂ and the "
                 "update law θ̂'")
    summary = (f"actuators: L i' = -R i + v, τ = K_t i ({motors}); i_d = K_t⁻¹ τ_d, "
               f"z = i - i_d, v = R i + L i_d' - K_tᵀλ - K_z z with i_d' along {along}",)
    if adaptive is not None:
        summary += ("tuning function: θ̂' = Γτ, τ = -Yᵀs + wᵀMᵀL z with w = D⁻¹φ (the plant's "
                    "q'' = q̂'' - wθ̃) and M = ∂i_d/∂q'; one estimate cancels the θ̃ terms of "
                    "both steps",)
    quantities = dict(i_des=tuple(i_d), z_motor=tuple(z), i_des_dot=tuple(i_d_dot),
                      q_ddot=tuple(qdd))
    if adaptive is not None:
        quantities.update(tau_z=tuning, w=w)
    return Motors(states=tuple(q) + tuple(qd) + tuple(cur), control=tuple(u), V=V, V_dot=V_dot,
                  plant_rhs=plant_rhs, plan=plan, gains=tuple(gz), proof_subs=dict(sub_z),
                  quantities=quantities, summary=summary, xi_dot=xi_dot)
