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

Unknown inertial parameters (``robot_adaptive``) are refused: i_d' needs q'', and
q'' = D(q, θ)⁻¹(…) depends on θ through D⁻¹, not linearly, so the derivative of the
desired current is not available to the law and no estimate can cancel it.
"""
from __future__ import annotations

from dataclasses import dataclass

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


def refuse_unused(plant: Plant, options) -> None:
    """``Kz`` is the current loop's gain: refused (at its key) without ``actuators``."""
    if not plant.actuators and "Kz" in options.gains:
        raise options.gains.get("Kz").error(
            "gain Kz is the gain of the motor-current loop; the plant has no 'actuators'")


def refuse_adaptive(plant: Plant) -> None:
    """robot_adaptive with actuators: refused, naming why (module docstring)."""
    if not plant.actuators:
        return
    from .mechanics import mechanics
    D = mechanics(plant, check_definite=False).D
    inertial = sorted((s.name for s in plant.unknowns if D.has(s)))
    if inertial:
        why = (f"the unknown parameter(s) {', '.join(inertial)} enter the inertia matrix D, so "
               "q'' = D(q, θ)⁻¹(K_t i − C q' − G) depends on them through D⁻¹, not linearly: the "
               "derivative of the desired current i_d = K_t⁻¹(Y θ̂ − K s), which the voltage "
               "law needs, can neither be computed nor cancelled by an estimate")
    else:
        why = ("the unknown parameters do not enter D, but the derivative of the desired "
               "current then needs an estimate of them inside q'' (a tuning-function design "
               "that this version does not derive)")
    raise _err(plant, "actuators", f"robot_adaptive with actuators is not available: {why}; "
                                   "use robot_tracking (known parameters) or drop 'actuators' "
                                   "and command the torques")


def _ddot_name(q) -> str:
    return f"{q.name}_ddot"


def through_motors(plant: Plant, options, mech, graph: Graph, D: sp.Matrix, Cqd, G,
                   tau, lam, reference_rates: dict) -> Motors:
    """Backstep the desired torques ``tau`` through the motors (module docstring).

    ``D``, ``Cqd`` (C(q, q') q'), ``G`` are the graph's symbols of the mechanics; ``tau``
    the desired torques; ``lam`` λ with ∂V_m/∂q' = D λ; ``reference_rates`` maps each
    reference symbol to its time derivative.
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
    plan_rates.update(zip(qd, qdd))
    plan_rates.update(zip(cur, i_rate))
    # K_t i = D q'' + C q' + G: the currents in the coordinates (q, q', q'')
    keep_qdd = set(qdd)
    subs_vals = graph.inline([(sp.Add(*[D[k, j] * qdd[j] for j in range(n)]) + Cqd[k] + G[k])
                              / Kt[k] for k in range(n)], keep=lambda s: s in keep_qdd)
    plan = ProofPlan(
        rates=plan_rates, subs=dict(zip(cur, subs_vals)), keep=tuple(qdd),
        keep_derivatives_of=(),
        description="exact symbolic identity: the model accelerations q'' kept as symbols "
                    "(the plant's q'' is the same quantity), the currents rewritten by "
                    "K_t i = D q'' + C q' + G, then expanded")
    # the plant from the mechanics alone (not from the law's graph), so that the proof's
    # check that its q'' is the plant's compares two independent derivations
    from .robot import _plant_rhs
    torques = [Kt[k] * cur[k] for k in range(n)]
    plant_rhs = tuple(_plant_rhs(mech, torques)) + tuple(i_rate)
    motors = ", ".join(f"{a.coordinate.name}: L = {a.inductance}, R = {a.resistance}, "
                       f"K_t = {a.torque_constant}" for a in act)
    summary = (f"actuators: L i' = -R i + v, τ = K_t i ({motors}); i_d = K_t⁻¹ τ_d, "
               "z = i - i_d, v = R i + L i_d' - K_tᵀλ - K_z z with i_d' along the model "
               "q'' = D⁻¹(K_t i - C q' - G)",)
    quantities = dict(i_des=tuple(i_d), z_motor=tuple(z), i_des_dot=tuple(i_d_dot),
                      q_ddot=tuple(qdd))
    return Motors(states=tuple(q) + tuple(qd) + tuple(cur), control=tuple(u), V=V, V_dot=V_dot,
                  plant_rhs=plant_rhs, plan=plan, gains=tuple(gz), proof_subs=dict(sub_z),
                  quantities=quantities, summary=summary)
