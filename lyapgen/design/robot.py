"""Robot manipulators: PD + gravity compensation, Slotine–Li tracking (known model) and
Slotine–Li adaptive tracking (docs/theory.md §7).

The plant D(q) q'' + C(q, q') q' + G(q) = u comes from :mod:`lyapgen.design.mechanics`
(energies or an inertia matrix; C from the Christoffel symbols, so Ḋ − 2C is skew).

* ``robot_pd`` (eq. 105–112): u = −K_D q' − K_P (q − q_d) + G(q) for a set point q_d,
  V = ½(q'ᵀ D q' + ẽᵀ K_P ẽ), V' = −q'ᵀ K_D q' (LaSalle).
* ``robot_adaptive`` (eq. 113–124, corrected signs): e = q − q_d, q_r' = q_d' − Λe,
  s = q' − q_r', Y θ = D q_r'' + C q_r' + G, u = Y θ̂ − K s, θ̂' = −Γ Yᵀ s,
  V = ½(sᵀ D s + θ̃ᵀ Γ⁻¹ θ̃), V' = −sᵀ K s.
* ``robot_tracking``: the same with every parameter known, u = D q_r'' + C q_r' + G − K s,
  V = ½ sᵀ D s, V' = −sᵀ K s.

With ``actuators`` (motors L i' = −R i + v, torque K_t i) robot_pd and robot_tracking
backstep their torque law through the motor currents (:mod:`lyapgen.design.actuators`);
robot_adaptive too when the unknowns do not enter D, with one estimate and the tuning
function τ = −Yᵀs + wᵀMᵀLz (V' = −sᵀKs − zᵀK_z z).

The proofs use the plant's accelerations only through D q'' = u − C q' − G (the
:class:`~lyapgen.design.result.ProofPlan`'s ``implicit`` equations): ∂V/∂q' = D λ
with λ = q' (PD) or s (Slotine–Li), so V' never needs D⁻¹ and is a polynomial
identity in sin/cos of the coordinates.

References
----------
J.-J. E. Slotine, W. Li, "On the adaptive control of robot manipulators",
Int. J. Robotics Research 6(3), 1987. M. Takegaki, S. Arimoto, "A new feedback
method for dynamic control of manipulators", J. Dyn. Sys. Meas. Control 103, 1981.
"""
from __future__ import annotations

import sympy as sp

from ..errors import InternalError
from ..plant.model import Plant
from ..plant.model import design_error as _err
from ..plant.options import RobotAdaptiveOptions, RobotPdOptions, RobotTrackingOptions
from . import actuators as act
from . import adaptation as ad
from .gains import matrix_gain
from .graph import Graph
from .mechanics import Mechanics, mechanics, regressor
from .result import Claim, Design, ImplicitRates, ProofPlan

DEFAULT_KP = 20
DEFAULT_KD = 10
DEFAULT_LAMBDA = 5
DEFAULT_K = 10
DEFAULT_GAMMA = 1


def _sym(plant: Plant, name: str, key: str) -> sp.Symbol:
    if name in plant.names() or name in {v.name for v in plant.velocities}:
        raise _err(plant, key, f"the design needs the name '{name}', which the plant file already "
                               "declares; rename that parameter or input")
    return sp.Symbol(name, real=True)


def _plant_rhs(mech: Mechanics, inputs) -> tuple:
    """q' = q_dot, q'' = adj(D)(u − C q' − G)/det D: the true plant, no symbolic solve."""
    n = mech.n
    b = sp.Matrix(inputs) - mech.C * sp.Matrix(mech.qd) - mech.G
    if n == 1:
        acc = [b[0] / mech.D[0, 0]]
    else:
        adj = mech.D.adjugate()
        det = sp.factor_terms(sp.expand(mech.D.det(method="berkowitz")))
        acc = [sp.Add(*[adj[i, j] * b[j] for j in range(n)]) / det for i in range(n)]
    return tuple(mech.qd) + tuple(acc)


def _accelerations(plant: Plant, mech: Mechanics):
    return tuple(sp.Symbol(f"lg_{qk.name}_ddot", real=True) for qk in mech.q)


def _quad(a, M, b):
    return (sp.Matrix(a).T * M * sp.Matrix(b))[0]


# -- robot_pd -------------------------------------------------------------------

def _require_known(plant: Plant, why: str) -> None:
    """Refuse, at ``parameters``, a plant with unknown parameters (``why`` says what
    needs them known)."""
    if plant.unknowns:
        names = ", ".join(p.name for p in plant.unknown_parameters)
        raise _err(plant, "parameters", f"{why}, so every parameter must be known; {names} "
                                        f"{'is' if len(plant.unknowns) == 1 else 'are'} declared "
                                        "unknown (give values, or use robot_adaptive)")

def robot_pd(plant: Plant, options: RobotPdOptions) -> Design:
    """PD control plus gravity compensation to a set point (docs/theory.md §7, eq. 105–112).

    Parameters
    ----------
    plant : Plant
        A mechanical plant with every parameter known. The set point is the
        design key ``setpoint`` (a list, one number per coordinate: no
        REFERENCE) or, without it, the constant references ``q1_d, q2_d, ...``
        (REFERENCE), taken by the harness from a constant ``simulation.reference``.

    Returns
    -------
    Design
        u = −K_D q' − K_P (q − q_d) + G(q); V = ½(q'ᵀ D q' + ẽᵀ K_P ẽ);
        V' = −q'ᵀ K_D q'.

    Raises
    ------
    DesignError
        Unknown parameters, a time-varying reference, a malformed set point,
        or a plant refused by :func:`~lyapgen.design.mechanics.mechanics`.
    """
    _require_known(plant, "robot_pd compensates gravity with the true G(q)")
    options.refuse("cancellation")
    act.refuse_unused(plant, options)
    mech = mechanics(plant)
    n, q, qd = mech.n, mech.q, mech.qd
    reference, rates, rmap, qdes = _setpoint(plant, options, mech)
    Kp, gp, sub_p = matrix_gain(options.gains, "Kp", n, DEFAULT_KP)
    Kd, gd, sub_d = matrix_gain(options.gains, "Kd", n, DEFAULT_KD)
    graph = Graph(list(q) + list(qd) + list(reference))
    e = [graph.define(f"e{k + 1}", q[k] - qdes[k]) for k in range(n)]
    Gq = [graph.define(f"G{k + 1}", mech.G[k]) for k in range(n)]
    E, QD = sp.Matrix(e), sp.Matrix(qd)
    law = [(-(Kd * QD) - Kp * E)[k] + Gq[k] for k in range(n)]
    motors = None
    if plant.actuators:
        Dsym = _define_D(graph, mech.D)
        tau = [graph.define(f"tau{k + 1}_des", law[k]) for k in range(n)]
        motors = act.through_motors(plant, options, mech, graph, Dsym, _Cqd(graph, mech), Gq,
                                    tau, list(qd), dict(zip(reference, rates)))
        u = list(motors.control)
    else:
        u = [graph.define(f"u{k + 1}", law[k]) for k in range(n)]
        Dsym = _define_D(graph, mech.D)
    V = sp.Rational(1, 2) * _quad(qd, Dsym, qd) + sp.Rational(1, 2) * _quad(e, Kp, e)
    V_dot = -_quad(qd, Kd, qd)
    subs = dict(sub_p)
    subs.update(sub_d)
    assumptions = ("K_P = K_Pᵀ ≻ 0, K_D = K_Dᵀ ≻ 0",
                   "D(q) = D(q)ᵀ ≻ 0 (checked at sample configurations)",
                   "the parameters are known exactly (G(q) cancelled)")
    lasalle = (
        "LaSalle: V' = -q'ᵀK_Dq' ≤ 0 vanishes only where q' = 0; an invariant motion "
        "with q' ≡ 0 has q'' ≡ 0, so D q'' = -K_P(q - q_d) gives q = q_d. V is radially "
        "unbounded in (q - q_d, q') when D ≽ d_0 I, so (q_d, 0) is globally asymptotically "
        "stable (K_D ≻ 0 damps every joint).")
    text = "V' = -q'ᵀ K_D q' ≤ 0"
    if motors is None:
        plan = _plan(plant, mech, list(qd), "the PD law")
        states, plant_rhs, gains = tuple(q) + tuple(qd), _plant_rhs(mech, plant.inputs), gp + gd
        quantities = dict(e=tuple(e), G=tuple(Gq))
    else:
        V += motors.V
        V_dot += motors.V_dot
        subs.update(motors.proof_subs)
        text = "V' = -q'ᵀ K_D q' - zᵀ K_z z ≤ 0"
        assumptions += _MOTOR_ASSUMPTIONS
        lasalle = (
            "LaSalle: V' = -q'ᵀK_Dq' - zᵀK_zz ≤ 0 vanishes only where q' = 0 and z = 0; an "
            "invariant motion there has q'' ≡ 0, so D q'' = K_t z - K_D q' - K_P(q - q_d) - C q' "
            "gives q = q_d. V is radially unbounded in (q - q_d, q', z) when D ≽ d_0 I, so "
            "(q_d, 0, i_d) is globally asymptotically stable.")
        plan, states, plant_rhs = motors.plan, motors.states, motors.plant_rhs
        gains = gp + gd + list(motors.gains)
        quantities = dict(e=tuple(e), G=tuple(Gq), tau_des=tuple(tau), **motors.quantities)
    claim = Claim(V_dot, text, assumptions=assumptions, proof_subs=subs)
    summary = [f"mechanics: D(q) from {mech.source}, C(q, q') from the Christoffel symbols, "
               "G = ∂P/∂q; Ḋ - 2C skew (proven symbolically)",
               "set point: " + ("design.setpoint " + str(list(qdes)) if not reference
                                else "REFERENCE " + ", ".join(r.name for r in reference)),
               lasalle] + (list(motors.summary) if motors else [])
    return Design(
        method="robot_pd", plant=plant, states=states, inputs=plant.inputs,
        controller_states=(), xi0=(), reference=reference, reference_rates=rates,
        reference_map=rmap, parameters=(), gains=tuple(gains), graph=graph,
        control=tuple(u), xi_dot=(), lyapunov=V, claim=claim,
        plant_rhs=plant_rhs, quantities=quantities,
        error=tuple(e),
        proof_plan=plan, summary=tuple(summary))


_MOTOR_ASSUMPTIONS = ("K_z = K_zᵀ ≻ 0; L_k > 0 and K_t,k ≠ 0 (checked)",
                      "the motor constants L, R, K_t are known exactly")


def _Cqd(graph: Graph, mech: Mechanics) -> list:
    """C(q, q') q' as named quantities."""
    c = mech.C * sp.Matrix(mech.qd)
    return [graph.define(f"Cqd{k + 1}", c[k]) for k in range(mech.n)]


def _setpoint(plant: Plant, options: RobotPdOptions, mech: Mechanics):
    n = mech.n
    if options.setpoint is not None:
        vals = options.setpoint.values
        spec = plant.simulation
        if spec is not None and spec.reference is not None:
            raise _err(plant, "simulation.reference", "robot_pd with design.setpoint has no "
                                                      "reference; remove simulation.reference")
        return (), (), (), tuple(vals)
    spec = plant.simulation
    if spec is not None and spec.reference is not None:
        for c, r in zip(mech.q, spec.reference):
            if r.has(plant.t):
                raise _err(plant, f"simulation.reference.{c.name}",
                           f"robot_pd regulates to a constant set point, but the reference of "
                           f"{c.name} depends on t; use robot_adaptive to track a trajectory")
    ref = tuple(_sym(plant, f"{c.name}_d", "coordinates") for c in mech.q)
    return ref, tuple(sp.Integer(0) for _ in ref), tuple((k, 0) for k in range(n)), ref


def _define_D(graph: Graph, D: sp.Matrix) -> sp.Matrix:
    n = D.shape[0]
    syms = {}
    for a in range(n):
        for b in range(a, n):
            name = f"D{a + 1}{b + 1}" if n < 10 else f"D{a + 1}_{b + 1}"
            syms[(a, b)] = graph.define(name, D[a, b])
    return sp.Matrix(n, n, lambda a, b: syms[(min(a, b), max(a, b))])


def _plan(plant: Plant, mech: Mechanics, lam, what: str) -> ProofPlan:
    acc = _accelerations(plant, mech)
    rates = {qk: vk for qk, vk in zip(mech.q, mech.qd)}
    rates.update(zip(mech.qd, acc))
    b = sp.Matrix(plant.inputs) - mech.C * sp.Matrix(mech.qd) - mech.G
    return ProofPlan(
        rates=rates, subs={}, keep=(), keep_derivatives_of=(),
        description=("exact symbolic identity: q'' eliminated with D q'' = u - C q' - G "
                     f"(∂V/∂q' = D λ), then expanded; {what} inlined"),
        implicit=(ImplicitRates(tuple(acc), mech.D, tuple(b), tuple(lam)),))


# -- Slotine–Li quantities ------------------------------------------------------------
def _trajectory(plant: Plant, q, levels: int):
    """q_d and its first ``levels`` derivatives as REFERENCE (q1_d, q2_d, q1_d_d1, ...)."""
    n = len(q)
    qdes = [[_sym(plant, f"{c.name}_d" + (f"_d{k}" if k else ""), "coordinates") for c in q]
            for k in range(levels + 2)]
    reference = tuple(v for k in range(levels + 1) for v in qdes[k])
    rates = tuple(v for k in range(1, levels + 2) for v in qdes[k])
    rmap = tuple((i, k) for k in range(levels + 1) for i in range(n))
    return qdes, reference, rates, rmap


def _sliding(graph: Graph, q, qd, qdes, Lam):
    """e = q − q_d, q_r' = q_d' − Λe, q_r'' = q_d'' − Λe', s = q' − q_r' (named)."""
    n = len(q)
    E = sp.Matrix([graph.define(f"e{k + 1}", q[k] - qdes[0][k]) for k in range(n)])
    edot = sp.Matrix(qd) - sp.Matrix(qdes[1])
    qr1 = sp.Matrix([graph.define(f"qr{k + 1}_d1", (sp.Matrix(qdes[1]) - Lam * E)[k])
                     for k in range(n)])
    qr2 = sp.Matrix([graph.define(f"qr{k + 1}_d2", (sp.Matrix(qdes[2]) - Lam * edot)[k])
                     for k in range(n)])
    s = sp.Matrix([graph.define(f"s{k + 1}", qd[k] - qr1[k]) for k in range(n)])
    return E, qr1, qr2, s


# -- robot_tracking -----------------------------------------------------------------
def robot_tracking(plant: Plant, options: RobotTrackingOptions) -> Design:
    """Slotine–Li tracking with every parameter known (docs/theory.md §7).

    Parameters
    ----------
    plant : Plant
        A mechanical plant with every parameter known, optionally driven by motors
        (``actuators``).

    Returns
    -------
    Design
        e = q − q_d, q_r' = q_d' − Λe, s = q' − q_r', τ_d = D q_r'' + C q_r' + G − K s,
        V = ½ sᵀ D s, V' = −sᵀ K s. With ``actuators``: the voltages of
        :func:`lyapgen.design.actuators.through_motors`, V = ½ sᵀ D s + ½ zᵀ L z,
        V' = −sᵀ K s − zᵀ K_z z; REFERENCE then also holds the third derivative of
        q_d (the law differentiates τ_d, which holds q_d'').

    Raises
    ------
    DesignError
        Unknown parameters, ``Kz`` without actuators, or a plant refused by
        :func:`mechanics`.
    """
    _require_known(plant, "robot_tracking uses the model D, C, G")
    options.refuse("cancellation")
    act.refuse_unused(plant, options)
    mech = mechanics(plant)
    n, q, qd = mech.n, mech.q, mech.qd
    qdes, reference, rates, rmap = _trajectory(plant, q, 3 if plant.actuators else 2)
    Lam, g_l, sub_l = matrix_gain(options.gains, "Lambda", n, DEFAULT_LAMBDA)
    K, g_k, sub_k = matrix_gain(options.gains, "K", n, DEFAULT_K)
    graph = Graph(list(q) + list(qd) + list(reference))
    E, qr1, qr2, s = _sliding(graph, q, qd, qdes, Lam)
    Dsym = _define_D(graph, mech.D)
    Gq = [graph.define(f"G{k + 1}", mech.G[k]) for k in range(n)]
    law = Dsym * qr2 + mech.C * qr1 + sp.Matrix(Gq) - K * s
    V = sp.Rational(1, 2) * _quad(s, Dsym, s)
    V_dot = -_quad(s, K, s)
    subs = {}
    for d in (sub_l, sub_k):
        subs.update(d)
    assumptions = ("K = Kᵀ ≻ 0, Λ = Λᵀ ≻ 0", "D(q) = D(q)ᵀ ≻ 0 (checked at sample configurations)",
                   "the parameters are known exactly (D, C, G in the law are the plant's)")
    text = "V' = -sᵀ K s ≤ 0"
    quantities = dict(e=tuple(E), qr_d1=tuple(qr1), qr_d2=tuple(qr2), s=tuple(s))
    summary = [f"mechanics: D(q) from {mech.source}, C(q, q') from the Christoffel symbols, "
               "G = ∂P/∂q; Ḋ - 2C skew (proven symbolically)"]
    gains = g_l + g_k
    if plant.actuators:
        tau = [graph.define(f"tau{k + 1}_des", law[k]) for k in range(n)]
        motors = act.through_motors(plant, options, mech, graph, Dsym, _Cqd(graph, mech), Gq,
                                    tau, list(s), dict(zip(reference, rates)))
        u = list(motors.control)
        V += motors.V
        V_dot += motors.V_dot
        subs.update(motors.proof_subs)
        text = "V' = -sᵀ K s - zᵀ K_z z ≤ 0"
        assumptions += _MOTOR_ASSUMPTIONS
        plan, states, plant_rhs = motors.plan, motors.states, motors.plant_rhs
        gains = gains + list(motors.gains)
        quantities.update(tau_des=tuple(tau), **motors.quantities)
        summary += list(motors.summary)
        summary.append("convergence: V' ≤ -2 min(λ_min(K)/d_1, λ_min(K_z)/max L)·V when "
                       "D(q) ≼ d_1 I, so s and z decay exponentially; s = e' + Λe then gives "
                       "e → 0")
    else:
        u = [graph.define(f"u{k + 1}", law[k]) for k in range(n)]
        plan = _plan(plant, mech, list(s), "the Slotine–Li law with the known model")
        states, plant_rhs = tuple(q) + tuple(qd), _plant_rhs(mech, plant.inputs)
        summary.append("convergence: V' = -sᵀKs ≤ -2 (λ_min(K)/d_1)·V when D(q) ≼ d_1 I, so s "
                       "decays exponentially; s = e' + Λe then gives e → 0")
    claim = Claim(V_dot, text, assumptions=assumptions, proof_subs=subs)
    return Design(
        method="robot_tracking", plant=plant, states=states, inputs=plant.inputs,
        controller_states=(), xi0=(), reference=reference, reference_rates=rates,
        reference_map=rmap, parameters=(), gains=tuple(gains), graph=graph,
        control=tuple(u), xi_dot=(), lyapunov=V, claim=claim, plant_rhs=plant_rhs,
        quantities=quantities, error=tuple(E), proof_plan=plan, summary=tuple(summary))


# -- robot_adaptive ----------------------------------------------------------------
def robot_adaptive(plant: Plant, options: RobotAdaptiveOptions) -> Design:
    """Slotine–Li adaptive tracking with an automatically derived regressor (docs/theory.md §7).

    Parameters
    ----------
    plant : Plant
        A mechanical plant with at least one unknown parameter; the dynamics must
        be linear in some combinations of the unknown parameters. With ``actuators``
        the unknowns must not enter the inertia matrix D.

    Returns
    -------
    Design
        REFERENCE = (q_d, q_d', q_d'') per coordinate (and q_d''' with actuators);
        ξ = θ̂ (the base lumped parameters); ``parameters`` = the unknown physical
        parameters, V uses θ̃ = θ(physical) − θ̂. V' = −sᵀ K s; with ``actuators``
        (:func:`lyapgen.design.actuators.through_motors` with the tuning function)
        V = ½sᵀDs + ½zᵀLz + ½θ̃ᵀΓ⁻¹θ̃, V' = −sᵀ K s − zᵀK_z z.

    Raises
    ------
    DesignError
        No unknown parameter, parameters entering without a linear
        reparameterisation, unknowns in D with ``actuators``, ``Kz`` without
        actuators, or a plant refused by :func:`mechanics`.
    """
    if not plant.unknowns:
        raise _err(plant, "parameters", "robot_adaptive estimates unknown parameters, but none is "
                                        "declared unknown (use robot_pd for a known plant)")
    options.refuse("cancellation")
    act.refuse_adaptive(plant)
    act.refuse_unused(plant, options)
    mech = mechanics(plant)
    reg = regressor(plant, mech)
    n, q, qd = mech.n, mech.q, mech.qd
    p = reg.Y.shape[1]
    if p == 0:
        raise _err(plant, "parameters", "the unknown parameters do not enter the dynamics")
    motored = bool(plant.actuators)
    qdes, reference, rates, rmap = _trajectory(plant, q, 3 if motored else 2)
    Lam, g_l, sub_l = matrix_gain(options.gains, "Lambda", n, DEFAULT_LAMBDA)
    K, g_k, sub_k = matrix_gain(options.gains, "K", n, DEFAULT_K)
    Gamma, g_g, sub_g = matrix_gain(options.gains, "gamma", p, DEFAULT_GAMMA)

    # estimates of the base parameters
    hats, xi0 = [], []
    nominal = {pp.symbol: pp.nominal for pp in plant.unknown_parameters}
    taken = set(plant.names()) | {v.name for v in qd}
    for j, th in enumerate(reg.lumped):
        name = f"{th.name}_hat" if th.is_Symbol else f"theta{j + 1}_hat"
        if name in taken:
            name = f"lg_theta{j + 1}_hat"
        taken.add(name)
        hats.append(sp.Symbol(name, real=True))
        xi0.append(sp.nsimplify(th.xreplace(nominal)))

    graph = Graph(list(q) + list(qd) + list(reference) + hats)
    E, qr1, qr2, s = _sliding(graph, q, qd, qdes, Lam)
    place = dict(zip(reg.v, qr1))
    place.update(zip(reg.a, qr2))
    Y = sp.Matrix(n, p, lambda k, j: graph.define(f"Y{k + 1}_{j + 1}", reg.Y[k, j].xreplace(place)))
    Y0 = sp.Matrix([graph.define(f"Y0_{k + 1}", reg.Y0[k].xreplace(place)) for k in range(n)])
    TH = sp.Matrix(hats)
    torque = Y * TH + Y0 - K * s
    rob = ad.robust(options.adaptation, list(E))
    boxes = None
    if rob.mode == "projection":
        ad.check_projection(plant, rob, Gamma)
        boxes = ad.interval_bounds(plant, reg.lumped)
        if boxes is None:
            raise _err(plant, "design.adaptation", "projection needs finite bounds of the lumped "
                                                   "parameters over the box of the bounds")
    layers = []

    def update_law(tau_z):
        """θ̂' = Γτ (modified), τ = −Yᵀs (+ the motors' part ``tau_z``)."""
        tau = -(Y.T * s)
        if tau_z is not None:
            tau = tau + sp.Matrix(tau_z)
        est = ad.Estimate(tuple(hats), tuple(reg.lumped), tuple(xi0), Gamma, tau,
                          law=Gamma * tau if tau_z is not None else -(Gamma * Y.T * s),
                          bounds=boxes)
        law, lay = ad.update(graph, rob, est, "theta_hat")
        layers.append((est, lay))
        return law

    motors = None
    if motored:
        Dsym = _define_D(graph, mech.D)
        tau_d = [graph.define(f"tau{k + 1}_des", torque[k]) for k in range(n)]
        # Ĝ = G_0 + φθ̂: the gravity at the estimate (D, C known: Y = φ(q), no v, a)
        zero = {x: 0 for x in reg.v + reg.a}
        if reg.Y.has(*(reg.v + reg.a)):   # pragma: no cover - refuse_adaptive refused it
            raise InternalError("robot_adaptive with actuators: the regressor depends on the "
                                "accelerations or velocities although D is known")
        phi = sp.Matrix(n, p, lambda k, j: graph.define(f"phi{k + 1}_{j + 1}",
                                                        reg.Y[k, j].xreplace(zero)))
        Ghat = [graph.define(f"G{k + 1}_hat", (phi * TH)[k] + reg.Y0[k].xreplace(zero))
                for k in range(n)]
        motors = act.through_motors(
            plant, options, mech, graph, Dsym, _Cqd(graph, mech), Ghat, tau_d, list(s),
            dict(zip(reference, rates)),
            adaptive=act.Adaptive(phi, tuple(hats), tuple(reg.lumped), update_law))
        u = list(motors.control)
        xi_dot = motors.xi_dot
    else:
        u = [graph.define(f"u{k + 1}", torque[k]) for k in range(n)]
        xi_dot = tuple(update_law(None))
        Dsym = _define_D(graph, mech.D)
    est, lay = layers[0]
    theta_true = sp.Matrix(reg.lumped)
    err = theta_true - TH
    V = sp.Rational(1, 2) * _quad(s, Dsym, s) + sp.Rational(1, 2) * (err.T * Gamma.inv() * err)[0]
    V_dot = -_quad(s, K, s)
    text = "V' = -sᵀ K s ≤ 0"
    subs = {}
    for d in (sub_l, sub_k, sub_g):
        subs.update(d)
    assumptions = ("K = Kᵀ ≻ 0, Λ = Λᵀ ≻ 0, Γ = Γᵀ ≻ 0",
                   "D(q) = D(q)ᵀ ≻ 0 (checked at sample configurations)",
                   "the unknown parameters are constant")
    if motors is not None:
        V += motors.V
        V_dot += motors.V_dot
        subs.update(motors.proof_subs)
        text = "V' = -sᵀ K s - zᵀ K_z z ≤ 0"
        assumptions += _MOTOR_ASSUMPTIONS
    claim = Claim(V_dot, text, assumptions=assumptions, proof_subs=subs)
    if rob.active:
        V_dot2, slack, text, _, _ = ad.modified_claim(
            rob, [est], [lay], V_dot, claim.text,
            why="sᵀKs is not compared with ½sᵀD(q)s: D(q) need not be bounded in q")
        claim = Claim(V_dot2, text, slack=slack, assumptions=claim.assumptions +
                      (("θ ∈ Ω (the box of bounds)",) if rob.mode == "projection" else ()),
                      proof_subs=subs)
    mapping = "; ".join(f"{h.name} estimates {th}" for h, th in zip(hats, reg.lumped))
    merged = [m for m in reg.monomials if m not in reg.base]
    summary = [
        f"mechanics: D(q) from {mech.source}, C(q, q') from the Christoffel symbols, G = ∂P/∂q; "
        "Ḋ - 2C skew (proven symbolically)",
        f"regressor: Y is {n}x{p}; {len(reg.monomials)} parameter monomial(s) "
        f"({', '.join(str(m) for m in reg.monomials)}) reduced to {p} base parameter(s)",
        "lumped (base) parameters, physical -> lumped: " + mapping,
    ]
    quantities = dict(e=tuple(E), qr_d1=tuple(qr1), qr_d2=tuple(qr2), s=tuple(s),
                      Y=tuple(tuple(Y.row(k)) for k in range(n)), Y0=tuple(Y0),
                      lumped=reg.lumped, theta_hat=tuple(hats))
    if motors is None:
        plan = _plan(plant, mech, list(s), "the Slotine–Li law and Y θ = D q_r'' + C q_r' + G")
        states, plant_rhs, gains = tuple(q) + tuple(qd), _plant_rhs(mech, plant.inputs), ()
        summary.append("convergence: V ≥ 0 and V' = -sᵀKs ≤ 0 bound s and θ̂; s ∈ L2 with s' "
                       "bounded gives s → 0 (Barbalat), and s = e' + Λe then gives e → 0 and "
                       "e' → 0")
    else:
        plan, states, plant_rhs = motors.plan, motors.states, motors.plant_rhs
        gains = motors.gains
        quantities.update(tau_des=tuple(tau_d), **motors.quantities)
        summary += list(motors.summary)
        summary.append("convergence: V ≥ 0 and V' = -sᵀKs - zᵀK_z z ≤ 0 bound s, z and θ̂; "
                       "s, z ∈ L2 with s', z' bounded give s → 0 and z → 0 (Barbalat), and "
                       "s = e' + Λe then gives e → 0 and e' → 0")
    if merged:
        summary.append("merged into base parameters (dependent regressor columns): "
                       + ", ".join(str(m) for m in merged))
    return Design(
        method="robot_adaptive", plant=plant, states=states, inputs=plant.inputs,
        controller_states=tuple(hats), xi0=tuple(xi0), reference=reference, reference_rates=rates,
        reference_map=rmap, parameters=plant.unknowns,
        gains=tuple(g_l + g_k + g_g + list(rob.gains) + list(gains)), graph=graph,
        control=tuple(u), xi_dot=xi_dot, lyapunov=V, claim=claim,
        plant_rhs=plant_rhs, quantities=quantities, error=tuple(E),
        proof_plan=plan,
        summary=tuple(summary), rate_check=rob.leaks)
