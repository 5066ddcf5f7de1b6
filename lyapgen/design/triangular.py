"""Multi-input strict-feedback plants: chains whose inputs enter triangularly (eq. 143).

The plant is m chains, one per input. Inside chain j the equations are in
(parametric) strict-feedback form in the chain's own states,

    x_{j,i}' = f_{j,i}(x̄_{j,i}) + g_{j,i}(x̄_{j,i}) x_{j,i+1},          i < ρ_j,

and its last equation may depend on every state and on the inputs of the chains
before it,

    x_{j,ρ_j}' = f_j(x, u_1, …, u_{j−1}) + g_jj(x) u_j,   g_jj bounded away from 0.

lyapgen finds the chains and their order from the dynamics (:func:`find_chains`):
an input that enters only one equation is the last chain's input, that equation is
the chain's last one, and the chain is followed back through the states that drive
it. The design then runs the scalar recursion on each chain in that order (docs/theory.md
§13): chain j's last step solves for u_j with u_1 … u_{j−1} already known functions
of the state, so no input is ever differentiated. V = Σ_j V_j.

With a single estimate θ̂ (``tuning_functions``) the steps of all chains form one
sequence s = 1 … n in design order, the tuning function τ_s runs on across chains
(τ_n = Σ over every chain's w z), and the correction Σ_{s'<s} z_{s'} ∂α_{prev(s')}/∂θ̂ Γ w_s
runs over every earlier step that has a predecessor in its own chain; V' = −Σ c z²
holds exactly as for one chain. ``adaptive_backstepping`` gives step s of chain j
its own estimate of the parameters that appear in chain j.

Robust adaptation (docs/theory.md §10, §13): σ; e1 with the smooth leakage ν√(z² + ε²)
(tuning functions: z the first chain's first error; adaptive backstepping: each chain's own);
projection with adaptive backstepping, each law C^k where the recursion differentiates it k
times (measured, :func:`projection_orders`), and with tuning functions: Proj(Γτ_s) in α_s and
w_s∘e_s in its cross terms over the one sequence of steps, the layers C^m with m measured
(:func:`tf_projection_order`; chains of length 1 only: the Lipschitz ramps). Nonlinear
damping −κ_k|ψ_k|²z_k, ψ_k = ∂z_k/∂x over every state (§11).
Weighted V (eq. 149, §12) along each chain: ``design.weights`` is one list κ_2..κ_ρ per input's
chain (:func:`_chain_weights`), V = Σ ρ_k z_k²/2, α_k cancels κ_k z_(k−1) of its own chain,
τ_s = τ_(s−1) + ρ_s w_s z_s and adaptive backstepping's estimates carry ρ_k.

Quantities are numbered by the state whose equation the step belongs to: z_k, α_k,
c_k, w_k, τ_k (and θ̂_k) go with the k-th state of ``states``.
"""
from __future__ import annotations

from dataclasses import dataclass
from types import SimpleNamespace

import sympy as sp

from .. import progress
from ..errors import PlantError
from ..plant.model import Plant
from ..plant.model import design_error as _err
from ..plant.options import AdaptiveBacksteppingOptions, BacksteppingOptions
from . import adaptation as ad
from .gains import given_gain, later_products, matrix_gain, step_gains
from .graph import Graph
from .result import Claim, Design, ProofPlan
from .strict_feedback import (
    _DAMPING_SQUARE,
    DEFAULT_C,
    DEFAULT_GAMMA,
    _damping_gains,
    _proj_increment,
    _proj_rate,
    _selective_terms,
)
from .structure import split_equation, unknowns_for

# -- structure --------------------------------------------------------------------


@dataclass(frozen=True)
class Chain:
    """One chain x_{j,1} … x_{j,ρ} driven by ``input`` (in design order ``index``).

    ``f[i]``, ``g[i]`` are step i's drift and gain (``f[-1]`` may contain the inputs
    of earlier chains); with unknown parameters ``phi[i]`` holds ∂f_i/∂θ_l per
    parameter of ``theta`` and ``f0[i]`` the rest.
    """

    index: int
    input: sp.Symbol
    states: tuple
    f: tuple
    g: tuple
    phi: tuple
    f0: tuple

    def describe(self) -> str:
        return " → ".join(s.name for s in self.states) + f" ← {self.input.name}"


@dataclass(frozen=True)
class Triangular:
    chains: tuple          # in design order: chain j may use the inputs of chains < j
    theta: tuple


def _names(syms) -> str:
    return ", ".join(s.name for s in syms)


def _order_inputs(plant: Plant):
    """(inputs in design order, their last equations), or raise naming the coupling."""
    x, inputs = plant.states, plant.inputs
    enters = {u: [xi for xi, e in zip(x, plant.dynamics) if e.has(u)] for u in inputs}
    for u in inputs:
        if not enters[u]:
            raise _err(plant, "inputs", f"the input {u.name} enters no equation of the dynamics")
    remaining = list(inputs)
    ends_taken: set = set()
    order = []
    while remaining:
        free = [u for u in remaining if len([s for s in enters[u] if s not in ends_taken]) == 1]
        if not free:
            u = remaining[0]
            where = [s for s in enters[u] if s not in ends_taken]
            others = [v.name for v in remaining if v != u and any(plant.dynamics[x.index(s)].has(v)
                                                                  for s in where)]
            key = f"dynamics.{where[0].name}"
            also = f" (as do {', '.join(others)})" if others else ""
            eqs = ", ".join(s.name + "'" for s in where)
            raise _err(plant, key, f"the input {u.name} enters {eqs}{also}: the inputs do not "
                                   f"enter triangularly (eq. 143 needs an order of the inputs in "
                                   f"which each one's chain may use only the inputs before it)")
        u = free[-1]            # decoupled chains keep the declared order
        end = [s for s in enters[u] if s not in ends_taken][0]
        ends_taken.add(end)
        order.append((u, end))
        remaining.remove(u)
    order.reverse()
    return order


def _walk_back(plant: Plant, end, ends: set, taken: dict) -> list:
    """The chain that ends at ``end``: follow back the unique equation each state drives.

    Chains are walked from the last in the triangular order to the first; the states of
    chains already walked are skipped, since their inner equations may use the states
    of earlier chains.
    """
    x, dyn = plant.states, plant.dynamics
    chain = [end]
    while True:
        head = chain[0]
        drivers = [a for a, e in zip(x, dyn)
                   if a != head and a not in ends and a not in taken and a not in chain
                   and e.has(head)]
        if not drivers:
            return chain
        if len(drivers) > 1:
            raise _err(plant, f"dynamics.{drivers[1].name}",
                       f"{head.name} enters both {drivers[0].name}' and {drivers[1].name}'; in a "
                       f"chain each state drives only the equation before it (x_i' = f_i + g_i "
                       f"x_(i+1))")
        chain.insert(0, drivers[0])


def find_chains(plant: Plant, *, method: str, adaptive: bool) -> Triangular:
    """Find the chains of a multi-input strict-feedback plant and decompose them.

    Raises
    ------
    DesignError
        Naming the equation and the term that breaks the triangular form.
    """
    x = plant.states
    theta = unknowns_for(plant, method, adaptive)
    order = _order_inputs(plant)
    ends = {end for _, end in order}
    taken: dict = {}
    walks = []
    for u, end in reversed(order):
        states = _walk_back(plant, end, ends, taken)
        for s in states:
            taken[s] = u
        walks.insert(0, (u, states))
    loose = [s for s in x if s not in taken]
    if loose:
        s = loose[0]
        raise _err(plant, f"dynamics.{s.name}",
                   f"{s.name} belongs to no chain: no input reaches it through x_i' = f_i + g_i "
                   f"x_(i+1) (a multi-input strict-feedback plant is one chain per input)")
    chains = []
    earlier: list = []
    before: list = []          # the states of the earlier chains
    for j, (u, states) in enumerate(walks):
        chains.append(_decompose(plant, j, u, states, tuple(earlier), tuple(before), theta,
                                 adaptive))
        earlier.append(u)
        before.extend(states)
    tri = Triangular(tuple(chains), theta)
    outputs = plant.outputs or ((plant.output,) if plant.output is not None else ())
    firsts = {c.states[0]: c for c in chains}
    for y in outputs:
        if y not in firsts:
            raise _err(plant, "output", f"output {y.name} is not the first state of a chain; the "
                                        f"chains start at {_names(firsts)}")
    return tri


def order_hint(plant: Plant, method: str):
    """For a single-input plant refused by the strict-feedback test: if the plant is one
    chain with its states listed in another order, say which order (else None)."""
    adaptive = method != "backstepping"
    if plant.kind != "state" or bool(plant.unknowns) != adaptive:
        return None
    try:
        tri = find_chains(plant, method=method, adaptive=adaptive)
    except PlantError:
        return None
    order = tri.chains[0].states
    if tuple(order) == tuple(plant.states):
        return None
    return (f"the plant is in strict-feedback form with the states in the order "
            f"[{_names(order)}]: list them so under 'states' (and in x0)")


def _decompose(plant, j, u, states, earlier, before, theta, adaptive) -> Chain:
    x = plant.states
    rho = len(states)
    f, g, phi, f0 = [], [], [], []
    for i, xi in enumerate(states):
        e = plant.dynamics[x.index(xi)]
        key = f"dynamics.{xi.name}"
        last = i == rho - 1
        nxt = u if last else states[i + 1]
        if last:
            allowed = set(x) | {u} | set(earlier) | set(theta)
        else:
            allowed = set(states[: i + 2]) | set(before) | set(theta)
        extra = sorted(e.free_symbols - allowed,
                       key=lambda s: (x.index(s) if s in x else len(x), s.name))
        if extra:
            bad = extra[0]
            if bad in plant.inputs:
                raise _err(plant, key, f"{xi.name}' depends on the input {bad.name}, which comes "
                                       f"after {u.name} in the triangular order; the inputs do "
                                       f"not enter triangularly (eq. 143)")
            raise _err(plant, key, f"{xi.name}' depends on {bad.name}, so chain "
                                   f"{_names(states)} is not in strict-feedback form: it allows "
                                   f"{_names(states[: i + 2])} here")
        gi = sp.diff(e, nxt)
        if gi.has(nxt) or any(gi.has(v) for v in earlier):
            raise _err(plant, key, f"{xi.name}' is not affine in {nxt.name} with a state-dependent "
                                   f"coefficient (its coefficient is {gi})")
        fi, ph, f0i = split_equation(plant, key, xi, e, nxt, gi, theta, x, last=last,
                                     adaptive=adaptive)
        if theta:
            phi.append(ph)
            f0.append(f0i)
        f.append(fi)
        g.append(gi)
    return Chain(j, u, tuple(states), tuple(f), tuple(g), tuple(phi), tuple(f0))


# -- the recursion ----------------------------------------------------------------


@dataclass
class _Step:
    """Step i of chain ``chain``: the equation of state ``x`` (STATES index ``k``)."""

    chain: Chain
    i: int
    k: int
    x: sp.Symbol
    last: bool
    c: sp.Symbol
    yr: tuple               # the chain's y_r, y_r', … (zeros when the chain is regulated)
    f: sp.Expr = None       # opaque drift (f_i, or f_i0 in adaptive designs); None: see raw_f
    g: sp.Expr = None
    phi: tuple = ()
    raw_f: sp.Expr = None   # the plant's own term (earlier inputs as symbols)
    raw_phi: tuple = ()
    z: sp.Expr = None
    alpha: sp.Expr = None


class _Recursion:
    """What the three methods share: chains, references, gains, the plant's terms, and
    the closed-loop rates known so far (a state's rate is known once every input in its
    equation has its law)."""

    def __init__(self, plant: Plant, options: BacksteppingOptions, method: str, adaptive: bool):
        self.rob = _robust(options) if adaptive else ad.Robust("none")
        self.robust_summary = ()
        self.e1: dict = {}          # chain index -> its smooth e1 Robust (leakage ν√(z² + ε²))
        self.plant = plant
        self.options = options
        self.tri = tri = find_chains(plant, method=method, adaptive=adaptive)
        self.adaptive = adaptive
        self.x = x = plant.states
        self.graph = G = Graph(list(x))
        self.gains = step_gains(options.gains, "c", len(x), DEFAULT_C)
        # nonlinear damping (docs/theory.md §11): κ_k per state, x' = f + δ in the plant model
        if options.damping is not None and len(options.damping.values) != len(x):
            raise options.damping.error(f"damping on triangular chains needs {len(x)} values "
                                        f"(one per state: each state's equation is one step), "
                                        f"got {len(options.damping.values)}")
        self.kappa = tuple(k.symbol for k in _damping_gains(options.damping, len(x)))
        self.gains.extend(_damping_gains(options.damping, len(x)))
        self.delta = tuple(sp.Symbol(f"delta_{v.name}", real=True) for v in x) \
            if self.kappa else ()
        self.psi: dict = {}         # step k -> {state: ∂z_k/∂state} (damping)
        theta = tri.theta
        p = len(theta)
        outputs = plant.outputs or ((plant.output,) if plant.output is not None else ())
        self.ref_syms = []          # per output: y_r, y_r', … (extended when a rate needs it)
        self.ref_stem = []
        yr_of = {}
        for o, y in enumerate(outputs):
            chain = next(c for c in tri.chains if c.states[0] == y)
            stem = "yr" if len(outputs) == 1 else f"yr{o + 1}"
            syms = [self._ref_symbol(stem, k) for k in range(len(chain.states) + 1)]
            self.ref_syms.append(syms)
            self.ref_stem.append(stem)
            yr_of[chain.index] = tuple(syms)
        self.by_chain = []
        self.known: dict = {}        # state -> closed-loop rate without the θ part
        self.regressor: dict = {}    # state -> φ of its equation (adaptive designs)
        self.estimate_rates: dict = {}
        self.laws: dict = {}
        for chain in tri.chains:
            rho = len(chain.states)
            yr = yr_of.get(chain.index, tuple(sp.Integer(0) for _ in range(rho + 1)))
            row = []
            for i, xi in enumerate(chain.states):
                k = x.index(xi)
                s = _Step(chain, i, k, xi, i == rho - 1, self.gains[k].symbol, yr)
                s.raw_f = chain.f0[i] if adaptive else chain.f[i]
                s.raw_phi = tuple(chain.phi[i]) if p else ()
                if not (s.last and self._uses_inputs(s)):
                    s.f = G.define(f"f{k + 1}" + ("0" if adaptive else ""), s.raw_f)
                    s.phi = tuple(G.define(f"phi{k + 1}" + (f"_{th.name}" if p > 1 else ""), e)
                                  for th, e in zip(theta, s.raw_phi))
                s.g = G.define(f"beta{k + 1}" if (adaptive and s.last) else f"g{k + 1}",
                               chain.g[i])
                row.append(s)
            for s in row[:-1]:
                nxt = row[s.i + 1].x
                self.known[s.x] = nxt + s.f if adaptive else s.f + s.g * nxt
                self.regressor[s.x] = s.phi
            self.by_chain.append(row)
        # weighted V (eq. 149, docs/theory.md §12) per chain: κ_k per state (1 at a chain's
        # first state), ρ_k = Π κ over the later steps of its chain, V ⊃ Σ ρ_k z_k²/2
        self.weight, self.rho, wgains = _chain_weights(plant, options.weights, tri, x)
        self.gains.extend(wgains)

    def leak_for(self, chain_index: int) -> ad.Robust:
        """The leakage of the estimates of chain ``chain_index`` (σ: the one Robust; e1: ν√(z² +
        ε²) with z the chain's first error, which must be defined; ν and ε join the gains once)."""
        if self.rob.mode != "e1":
            return self.rob
        rob = self.e1.get(chain_index)
        if rob is None:
            first = self.by_chain[chain_index][0]
            rob = ad.robust(self.options.adaptation, first.z, graph=self.graph, smooth=True)
            if not self.e1:
                self.gains.extend(rob.gains)
            self.e1[chain_index] = rob
        return rob

    def _ref_symbol(self, stem, k):
        sym = sp.Symbol(stem if k == 0 else f"{stem}_d{k}", real=True)
        self.graph.add_base(sym)
        return sym

    def ref_rate(self, r):
        """d/dt of a reference symbol; the REFERENCE vector grows if a law needs it."""
        for o, syms in enumerate(self.ref_syms):
            if r in syms:
                k = syms.index(r)
                if k + 1 == len(syms):
                    syms.append(self._ref_symbol(self.ref_stem[o], k + 1))
                return syms[k + 1]
        raise KeyError(r)  # pragma: no cover - every reference symbol is registered

    def _uses_inputs(self, s: _Step) -> bool:
        return any(e.has(u) for e in (s.raw_f,) + s.raw_phi for u in self.plant.inputs)

    def last_terms(self, s: _Step):
        """Drift and regressor of a last step, the earlier inputs replaced by their laws."""
        if s.f is not None:
            return s.f, s.phi
        G, k = self.graph, s.k
        p = len(self.tri.theta)
        sub = {u: self.laws[u] for u in self.plant.inputs if u in self.laws}
        f = G.define(f"f{k + 1}" + ("0" if self.adaptive else ""), s.raw_f.xreplace(sub))
        phi = tuple(G.define(f"phi{k + 1}" + (f"_{th.name}" if p > 1 else ""), e.xreplace(sub))
                    for th, e in zip(self.tri.theta, s.raw_phi))
        return f, phi

    def close_chain(self, s: _Step, law, f, phi):
        """Chain ``s.chain`` has its law: its last state's rate becomes known."""
        u = s.chain.input
        self.laws[u] = law
        self.known[s.x] = (s.g * law + f) if self.adaptive else (f + s.g * law)
        self.regressor[s.x] = phi

    def _state_deps(self, s: _Step, expr) -> list:
        deps = self.graph.deps(expr)
        out = []
        for v in self.x:
            if v not in deps:
                continue
            if v not in self.known:
                chain = next(c for c in self.tri.chains if v in c.states)
                raise _err(self.plant, f"dynamics.{v.name}",
                           f"the step of {s.x.name} needs {v.name}' along the closed loop, but "
                           f"{v.name}' contains the input {chain.input.name}, whose law comes "
                           f"later (chain order: "
                           f"{', '.join(c.input.name for c in self.tri.chains)}); the coupling "
                           f"between the chains is not triangular")
            out.append(v)
        return out

    def derivative_terms(self, s: _Step, prev):
        """The known part of α̇_prev: Σ ∂α/∂x_v (known rate of x_v) + reference and
        estimate terms (everything but the θ part, and θ̂' in tuning functions)."""
        G = self.graph
        out = [G.diff(prev, v) * self.known[v] for v in self._state_deps(s, prev)]
        deps = G.deps(prev)
        for syms in self.ref_syms:
            for r in list(syms):
                if r in deps:
                    out.append(G.diff(prev, r) * self.ref_rate(r))
        for th, rate in self.estimate_rates.items():
            if th in deps:
                out.append(G.diff(prev, th) * rate)
        return sp.Add(*out)

    def regressor_of(self, s: _Step, prev, phi, name_k):
        """w = φ_s − Σ_v ∂α_prev/∂x_v φ_v, one entry per unknown parameter."""
        G, theta = self.graph, self.tri.theta
        p = len(theta)
        deps = self._state_deps(s, prev) if s.i or prev != 0 else []
        out = []
        for ix in range(p):
            e = phi[ix] - sp.Add(*[G.diff(prev, v) * self.regressor[v][ix] for v in deps])
            out.append(G.define(f"w{name_k}" + (f"_{theta[ix].name}" if p > 1 else ""), e))
        return sp.Matrix(out)

    def opaque(self, extra) -> tuple:
        """Intermediates the z-coordinate proof keeps as symbols."""
        syms = list(extra)
        for row in self.by_chain:
            for s in row:
                if s.f is not None:
                    syms.append(s.f)
                syms.extend(s.phi)
                syms.append(s.g)
        return tuple(v for v in syms if self.graph.is_intermediate(v))

    def selective(self, s: _Step, z, source):
        return _selective_terms(SimpleNamespace(options=self.options, graph=self.graph), s.k, z,
                                source)

    def plan_rate(self, s: _Step):
        """The proof plan's x' for step ``s``: opaque terms; the plant's own where inputs enter
        (+ δ_k with damping)."""
        theta = self.tri.theta
        nxt = s.chain.input if s.last else s.chain.states[s.i + 1]
        f = s.f if s.f is not None else s.raw_f
        phi = s.phi if s.f is not None or s.phi else s.raw_phi
        dk = self.delta[s.k] if self.delta else sp.Integer(0)
        if self.adaptive:
            gain = s.g if s.last else 1
            return gain * nxt + sum((ph * th for ph, th in zip(phi, theta)), sp.Integer(0)) + f \
                + dk
        return f + s.g * nxt + dk

    def damp(self, s: _Step, prev):
        """−κ_k|ψ_k|²z_k, ψ_k = ∂z_k/∂x = e_k − ∂α_prev/∂x over every state α_prev depends on
        (other chains' included): with x' = f + δ, z_k' gains ψ_kᵀδ (docs/theory.md §11)."""
        if not self.kappa:
            return sp.Integer(0)
        psi = {s.x: sp.Integer(1)}
        if s.i:
            for v in self._state_deps(s, prev):
                psi[v] = psi.get(v, 0) - self.graph.diff(prev, v)
        self.psi[s.k] = psi
        sq = self.graph.define(f"psi{s.k + 1}_sq", sp.Add(*[q ** 2 for q in psi.values()]))
        return -self.kappa[s.k] * sq * s.z

    def z_rates(self, zs):
        """(ρ_k c_k, ρ_k/2, z_k²) per step: −Σρ_k c_k z_k² against V ⊃ Σρ_k z_k²/2."""
        half = sp.Rational(1, 2)
        return [(r * g.symbol, r * half, zi ** 2) for r, g, zi in zip(self.rho, self.gains, zs)]

    def damping_claim(self, zs):
        """(d, slack) of the damping: ρ_k(z_kψ_kᵀδ − κ_k|ψ_k|²z_k²) = −ρ_kκ_kΣ_v(ψ_{k,v}z_k −
        δ_v/(2κ_k))² + ρ_kΣ_v δ_v²/(4κ_k), v over ψ_k's states; (0, ()) without damping."""
        if not self.kappa:
            return sp.Integer(0), ()
        return ad.damping_squares(
            (self.rho[k], self.kappa[k],
             [(q * zk, self.delta[self.x.index(v)]) for v, q in self.psi[k].items()],
             _DAMPING_SQUARE.format(i=k + 1))
            for k, zk in enumerate(zs))

    def finish(self, method, xi, xi_dot, V, claim, plan, quantities, xi0=(), *,
               ultimate_bound=None, rate_check=False) -> Design:
        plant = self.plant
        reference, rates, rmap = [], [], []
        for o, syms in enumerate(self.ref_syms):
            reference.extend(syms)
            rates.extend(syms[1:] + [sp.Symbol(f"{self.ref_stem[o]}_d{len(syms)}", real=True)])
            rmap.extend((o, k) for k in range(len(syms)))
        summary = tuple(f"chain {c.index + 1}: {c.describe()}" for c in self.tri.chains)
        return Design(
            method=method, plant=plant, states=self.x, inputs=plant.inputs,
            controller_states=tuple(xi), xi0=tuple(xi0), reference=tuple(reference),
            reference_rates=tuple(rates), reference_map=tuple(rmap),
            parameters=self.tri.theta, gains=tuple(self.gains), graph=self.graph,
            control=tuple(self.laws[u] for u in plant.inputs), xi_dot=tuple(xi_dot),
            lyapunov=V, claim=claim, quantities=quantities,
            plant_rhs=tuple(e + (self.delta[k] if self.delta else 0)
                            for k, e in enumerate(plant.dynamics)),
            proof_plan=plan, summary=summary + self.robust_summary,
            ultimate_bound=ultimate_bound, rate_check=rate_check, uncertain=self.delta,
            disturbance_map=tuple((dk, k) for k, dk in enumerate(self.delta)))

    def ordered(self, per_step: dict) -> tuple:
        """A per-step quantity in STATES order."""
        return tuple(per_step[k] for k in range(len(self.x)))

    def steps(self):
        n = sum(len(row) for row in self.by_chain)
        k = 0
        for row in self.by_chain:
            for s in row:
                k += 1
                progress.step(k, n)
                yield row, s


def _chain_weights(plant: Plant, weights, tri: Triangular, x):
    """``design.weights`` on triangular chains (eq. 149 along each chain, docs/theory.md §12).

    The key is one list per input's chain, in the order of ``inputs``: chain j's list is
    κ_2..κ_ρ of V_(j,i) = κ_(j,i) V_(j,i−1) + z_(j,i)²/2, exactly the single-chain key of
    that chain (``[]`` for a chain of one state). Returns (κ per state in STATES order, 1 at a
    chain's first state; ρ per state, ρ_(j,i) = Π_(l>i) κ_(j,l); the Gain records, named
    ``weight<k>`` after the state's index k like the gains c<k>). V = Σ_j Σ_i ρ_(j,i)z_(j,i)²/2:
    the chains' terms only add, since every step cancels the cross terms along its own chain
    and treats the other chains' states through their known closed-loop rates."""
    n = len(x)
    one = sp.Integer(1)
    kappa = [one] * n
    gains, given = [], {}
    if weights is not None:
        per = weights.per_chain
        shape = ", ".join(f"{c.input.name}: {len(c.states) - 1} (chain {c.describe()})"
                          for c in sorted(tri.chains, key=lambda c: plant.inputs.index(c.input)))
        if per is None:
            raise weights.error(f"weights on triangular chains is one list κ_2..κ_ρ per input's "
                                f"chain, in the order of inputs (V_i = κ_i V_(i-1) + z_i²/2 "
                                f"along each chain), e.g. [[4], []]; values per chain: {shape}")
        if all(len(c.states) == 1 for c in tri.chains):
            raise weights.error("weights need a chain of at least two steps (V_i = κ_i V_(i-1) "
                                f"+ z_i²/2, i ≥ 2); every chain has one state ({shape})")
        by_input = {c.input: c for c in tri.chains}
        for j, u in enumerate(plant.inputs):
            c = by_input[u]
            if len(per[j]) != len(c.states) - 1:
                raise weights.error(f"the chain of {u.name} ({c.describe()}) has "
                                    f"{len(c.states)} states: its list needs "
                                    f"{len(c.states) - 1} values κ_2..κ_{len(c.states)} (one per "
                                    f"step after the chain's first), got {len(per[j])}", f"[{j}]")
            given.update((x.index(xi), v) for xi, v in zip(c.states[1:], per[j]))
        for k in sorted(given):
            g = given_gain(f"weight{k + 1}", given[k])
            gains.append(g)
            kappa[k] = g.symbol
    rho = [one] * n
    for c in tri.chains:
        ks = [x.index(v) for v in c.states]
        for k, r in zip(ks, later_products([kappa[q] for q in ks])):
            rho[k] = r
    return tuple(kappa), tuple(rho), gains


def _claim_text(R: _Recursion, slack) -> str:
    if any(r != 1 for r in R.rho):
        return ("V' = -Σ ρ_i c_i z_i², ρ_i = Π κ_j over the later steps j of z_i's chain "
                "(weighted, eq. 149)" + (" + Σ ρ_i z_i h_i ≤ that (h_i: drift terms kept by "
                                         "selective cancellation)" if slack else ""))
    if not slack:
        return "V' = -Σ c_i z_i²  (every step of every chain)"
    return ("V' = -Σ c_i z_i² + Σ z_i h_i ≤ -Σ c_i z_i²  (h_i: drift terms kept by selective "
            "cancellation)")


def _plan(R: _Recursion, zs, alphas, subs, rates, tracking_form: str) -> ProofPlan:
    return ProofPlan(rates=rates, subs=subs, keep=R.opaque(zs),
                     keep_derivatives_of=R.opaque(alphas),
                     description="exact symbolic identity in the z-coordinates of every chain "
                                 f"({tracking_form}; partial derivatives kept as symbols)")


def _V_dot(R: _Recursion, zs):
    return -sp.Add(*[r * g.symbol * zi ** 2 for r, g, zi in zip(R.rho, R.gains, zs)])


def backstepping(plant: Plant, options: BacksteppingOptions) -> Design:
    """Backstepping on each chain of a triangular multi-input plant (known parameters).

    Returns
    -------
    Design
        Per chain: z_1 = x_1 − y_r, z_i = x_i − α_{i−1}, α_i as in docs/theory.md §1 with α̇ along
        every state it depends on; u_j = α_ρ with the earlier inputs' laws substituted;
        V = ½Σz², V' = −Σc z².
    """
    R = _Recursion(plant, options, "backstepping", adaptive=False)
    G = R.graph
    z, alpha, slack, subs, rates = {}, {}, [], {}, {}
    for row, s in R.steps():
        k = s.k
        if s.i == 0:
            s.z = G.define(f"z{k + 1}", s.x - s.yr[0])
        else:
            s.z = G.define(f"z{k + 1}", s.x - row[s.i - 1].alpha)
            subs[s.x] = s.z + row[s.i - 1].alpha
        f = R.last_terms(s)[0] if s.last else s.f
        h, why = R.selective(s, s.z, s.raw_f if s.f is not None else f)
        if why:
            slack.append((R.rho[s.k] * s.z * h, why))
        num = -s.c * s.z - (f - h) + R.damp(s, row[s.i - 1].alpha if s.i else 0)
        if s.i == 0:
            num += s.yr[1]
        else:
            p = row[s.i - 1]
            num += -R.weight[k] * p.g * p.z + R.derivative_terms(s, p.alpha)
        s.alpha = G.define(f"alpha{k + 1}", num / s.g)
        if s.last:
            R.close_chain(s, s.alpha, f, ())
        z[k], alpha[k] = s.z, s.alpha
        rates[s.x] = R.plan_rate(s)
    zs, alphas = R.ordered(z), R.ordered(alpha)
    V = sp.Rational(1, 2) * sp.Add(*[r * zi ** 2 for r, zi in zip(R.rho, zs)])
    claim = Claim(_V_dot(R, zs), _claim_text(R, slack), slack=tuple(slack),
                  assumptions=("g_i ≠ 0 and every chain's input gain g_jj(x) ≠ 0",))
    plan = _plan(R, zs, alphas, subs, rates, "x_{i+1} = z_{i+1} + α_i")
    bound = None
    if R.kappa:
        # V' ≤ −Σc z² + d ≤ −c0V + d, c0 = min(2c_k) (docs/theory.md §11)
        d_dist, dslack = R.damping_claim(zs)
        lc = ad.decay_claim(R.z_rates(zs), V, d_dist)
        claim = Claim(lc.V_dot, lc.text + " (nonlinear damping)",
                      slack=tuple(slack) + lc.slack + dslack, assumptions=claim.assumptions)
        bound = lc.d / lc.c0
        R.robust_summary = (f"nonlinear damping: V' ≤ -c0 V + d with c0 = {lc.c0}, "
                            f"d = {lc.d}; ultimate bound V ≤ d/c0",)
    return R.finish("backstepping", (), (), V, claim, plan, dict(z=zs, alpha=alphas),
                    ultimate_bound=bound)


def _adaptive_setup(plant: Plant, options: AdaptiveBacksteppingOptions, method: str):
    R = _Recursion(plant, options, method, adaptive=True)
    p = len(R.tri.theta)
    Gamma, ggains, gsubs = matrix_gain(options.gains, "gamma", p, DEFAULT_GAMMA)
    R.gains.extend(ggains)
    R.gains.extend(R.rob.gains)
    if R.rob.mode == "projection":
        bounds = ad.check_projection(plant, R.rob, Gamma)
        R.rob = ad.Robust("projection", origin=R.rob.origin, bounds=bounds)
    return R, p, Gamma, gsubs


def _robust(options):
    """The ``design.adaptation`` modification for triangular chains.

    σ is smooth at every order. e1 is always the smooth leakage ν√(e² + ε²) (C^∞), since
    in a chain of length ≥ 3, or through a later chain that uses an earlier chain's states,
    a later step differentiates the update law through α: its Robust is made per chain
    once the chain's first error exists (:meth:`_Recursion.leak_for`). Projection: see
    :func:`_adaptive_setup` (bounds, Γ diagonal), :func:`adaptive_backstepping` (each
    estimate's law C^k where k is how often the recursion differentiates it) and
    :func:`tuning_functions` (Proj(Γτ_s) in α_s, layers C^m, m measured likewise)."""
    opt = options.adaptation
    if opt.modification == "e1":
        return ad.Robust("e1", origin=opt)       # placeholder: the leakages are per chain
    return ad.robust(opt)


def _adaptive_finish(R: _Recursion, method, zs, alphas, slack, gsubs, subs, rates, xi, xi_dot,
                     V, quantities, xi0, estimates=(), groups=(), layers=()):
    """The Design, with the claim of the modification: ``estimates`` every estimate,
    ``groups`` (chain index, estimate) for e1's per-chain leakage, ``layers`` the
    projection's (s±, g±) per estimate."""
    claim = Claim(_V_dot(R, zs), _claim_text(R, slack), slack=tuple(slack),
                  assumptions=("Γ = Γᵀ > 0", "every chain's input gain β_j(x) ≠ 0"),
                  proof_subs=gsubs)
    plan = _plan(R, zs, alphas, subs, rates, "x_{i+1} = z_{i+1} + y_r^(i) + α_i")
    bound, rate_check = None, False
    zrates = R.z_rates(zs)
    mode = R.rob.mode
    d_dist, dslack = R.damping_claim(zs)
    damp = " (nonlinear damping)" if R.kappa else ""
    if mode in ("sigma", "e1"):
        # σ: V' = −Σc z² + Σ σθ̃ᵀ(θ̂ − θ0) ≤ −c0V + d (docs/theory.md §10), every z² a rate;
        # e1: ν√(z_j² + ε²) per chain j (z_j its first error), half of each c_j spent on it
        if mode == "sigma":
            lc = ad.leak_claim(R.rob, estimates, V, zrates, d_extra=d_dist)
        else:
            by_chain: dict = {}
            for j, e in groups:
                by_chain.setdefault(j, []).append(e)
            lc = ad.smooth_e1_claim(None, (), V, zrates, d_extra=d_dist, groups=[
                (R.e1[j], tuple(es), R.by_chain[j][0].k) for j, es in sorted(by_chain.items())])
        text = lc.text + damp if lc.c0 is not None or mode == "e1" else \
            f"{lc.text}{damp}; {ad.no_level('Γ is not diagonal')}"
        claim = Claim(lc.V_dot, text, slack=tuple(slack) + tuple(lc.slack) + dslack,
                      assumptions=claim.assumptions, proof_subs=gsubs)
        if lc.c0 is not None:
            bound = lc.d / lc.c0
            errs = ", ".join(str(R.e1[j].norm[1]) for j in sorted(R.e1))
            what = "σ-modification" if mode == "sigma" else \
                f"e1-modification (smooth leakage ν√(z² + ε²), z = {errs})"
            R.robust_summary = (f"{what}: V' ≤ -c0 V + d with c0 = {lc.c0}, "
                                f"d = {lc.d}; ultimate bound V ≤ d/c0",)
        else:
            rate_check = True
    elif mode == "projection":
        V_dot, pslack, text, _, _ = ad.modified_claim(R.rob, estimates, layers, claim.V_dot,
                                                     claim.text)
        if R.kappa:
            V_dot = V_dot + d_dist
            text = f"V' ≤ −W + d, d = {d_dist}{damp}; {text}"
        claim = Claim(V_dot, text, slack=tuple(slack) + tuple(pslack) + dslack,
                      assumptions=tuple(claim.assumptions) + ("θ ∈ Ω (the box of bounds)",
                                                              "Γ diagonal"),
                      proof_subs=gsubs)
        # θ̂ ∈ Ω_ε and θ ∈ Ω bound V_θ ≤ M; V' ≤ −Σc z² < 0 wherever V > M
        # with damping V' ≤ −Σc z² + d ≤ −c0(V − M) + d, c0 = min(2c_k): V' ≤ 0 for V ≥ M + d/c0
        bound = sum((ad.theta_error_bound(e) for e in estimates), sp.Integer(0)) + \
            d_dist / sp.Min(*[w / v for w, v, _ in zrates])
        smooth = sorted({e.smoothness for e in estimates if e.smoothness is not None})
        R.robust_summary = (f"projection onto the bounds (boundary layer "
                            f"{ad.PROJECTION_LAYER} of each width; "
                            + (f"laws C^k, k = {', '.join(map(str, smooth))}, where the "
                               f"recursion differentiates them" if smooth else
                               "Lipschitz: no step differentiates a law")
                            + f"): V' ≤ 0 whenever V > {bound} (θ̃ bounded by the boxes)",)
    elif R.kappa:
        # the pure gradient law: V' ≤ −Σc z² + d, but θ̂ may drift, so no level of V follows
        claim = Claim(claim.V_dot + d_dist, f"V' ≤ {claim.V_dot + d_dist}{damp}; "
                      f"{ad.NO_LEVEL_DRIFT}", slack=tuple(slack) + dslack,
                      assumptions=claim.assumptions, proof_subs=gsubs)
        rate_check = True
        R.robust_summary = ("nonlinear damping: " + claim.text,)
    return R.finish(method, xi, xi_dot, V, claim, plan, quantities, xi0=xi0,
                    ultimate_bound=bound, rate_check=rate_check)


def _adaptive_step(R: _Recursion, row, s: _Step, z, subs, slack):
    """z_s, the regressor's terms and the part of α_s both adaptive methods share."""
    G = R.graph
    prev = row[s.i - 1].alpha if s.i else sp.Integer(0)
    s.z = G.define(f"z{s.k + 1}", s.x - s.yr[s.i] - prev)
    if s.i:
        subs[s.x] = s.z + s.yr[s.i] + prev
    f, phi = R.last_terms(s) if s.last else (s.f, s.phi)
    ws = R.regressor_of(s, prev, phi, s.k + 1)
    h, why = R.selective(s, s.z, s.raw_f if s.f is not None else f)
    if why:
        slack.append((R.rho[s.k] * s.z * h, why))
    a = -(R.weight[s.k] * row[s.i - 1].z if s.i else 0) - s.c * s.z - (f - h) + R.damp(s, prev)
    if s.i:
        a += R.derivative_terms(s, prev)
    z[s.k] = s.z
    return prev, f, phi, ws, a


def _close(R: _Recursion, s: _Step, a, f, phi, alpha, rates):
    G = R.graph
    s.alpha = G.define(f"alpha{s.k + 1}", a)
    alpha[s.k] = s.alpha
    if s.last:
        law = G.define(s.chain.input.name, (s.alpha + s.yr[s.i + 1]) / s.g)
        R.close_chain(s, law, f, phi)
    rates[s.x] = R.plan_rate(s)


def tuning_functions(plant: Plant, options: AdaptiveBacksteppingOptions) -> Design:
    """Tuning functions over all chains of a triangular plant: one estimate θ̂.

    Returns
    -------
    Design
        The steps of all chains, in design order, share θ̂ and the running tuning
        function τ (so τ_n sums every chain's w z); θ̂' = Γτ_n,
        V = ½Σz² + ½θ̃ᵀΓ⁻¹θ̃, V' = −Σc z² (with ``weights``: ½Σρ_k z_k², τ_s = τ_(s−1) +
        ρ_s w_s z_s, V' = −Σρ_k c_k z_k²). With projection and a chain longer than one
        state (docs/theory.md §10, §13): θ̂' = Proj(Γτ_n), α_s holds ∂α_prev/∂θ̂ Proj(Γτ_s) and
        w_s∘e_s in its cross terms (e_s from τ_(s−1), τ_s in design order), so that
        Proj(Γτ_n) − Proj(Γτ_s) = Σ_(t>s) ρ_t z_t Γ(w_t∘e_t) cancels as Γτ_n − Γτ_s does;
        the layers are C^m with m the highest order the recursion differentiates them
        (:func:`tf_projection_order`); V' = −Σρ_k c_k z_k² + the projection's slack.
    """
    if options.adaptation.modification == "projection" and _tf_projects_in_alpha(plant, options):
        return _tuning_functions(plant, options, tf_projection_order(plant, options))[0]
    return _tuning_functions(plant, options, None)[0]


def _tf_projects_in_alpha(plant: Plant, options) -> bool:
    """Some chain has a second step, whose α holds ∂α_prev/∂θ̂ θ̂' (so Proj(Γτ_s))."""
    tri = find_chains(plant, method="tuning_functions", adaptive=True)
    return any(len(c.states) > 1 for c in tri.chains)


def tf_projection_order(plant: Plant, options: AdaptiveBacksteppingOptions) -> int:
    """How often the recursion differentiates the layers H(s±_j) of the projected tuning
    functions, measured: a first derivation with C^n layers (n states) records the highest
    order of the partial derivatives the graph takes of every s±_j (with respect to θ̂).
    The layers first enter α of the second step in design order, and each step differentiates
    what the earlier steps built at most once more, so that order is at most n − 2 and every
    partial of H_n = max(0, s)^(n+1) up to it is nonzero: the probe sees them all. C^m then
    suffices (the law, u and every α hold at most the m-th derivative, Lipschitz), m that
    order, or 0 (the ramps max(0, s)) if the layers are never differentiated."""
    with progress.labelled("measuring the layers' smoothness"):
        probe, ramps = _tuning_functions(plant, options, len(plant.states))
    orders = [probe.graph.derivative_order(v) for pair in ramps for v in pair]
    return max([m for m in orders if m is not None], default=0)


def _tuning_functions(plant: Plant, options: AdaptiveBacksteppingOptions, smooth):
    """``smooth``: None — θ̂' = Γτ_n or its modification, no α holds the projection (chains
    of length 1: the Lipschitz ramps); k — α_s holds Proj(Γτ_s) with C^k layers.
    Returns (Design, the layers (s⁺_j, s⁻_j) per component or None)."""
    R, p, Gamma, gsubs = _adaptive_setup(plant, options, "tuning_functions")
    G, theta = R.graph, R.tri.theta
    unknown = plant.unknown_parameters
    th_hat = tuple(sp.Symbol(f"{q.name}_hat", real=True) for q in unknown)
    for v in th_hat:
        G.add_base(v)
    TH = sp.Matrix(th_hat)
    nominal = tuple(q.nominal for q in unknown)
    proj = smooth is not None
    sfx = [f"_{t.name}" if p > 1 else "" for t in theta]
    ramps = None
    if proj:
        ramps = ad.projection_layers(G, ad.Estimate(th_hat, theta, nominal, Gamma, None,
                                                    bounds=R.rob.bounds, smoothness=smooth),
                                     "theta_hat")
    leak = None
    tau = sp.zeros(p, 1)
    root = None             # √(τ_(s−1)² + m²) of the previous step (projection)
    z, alpha, w, taus, slack, subs, rates = {}, {}, {}, {}, [], {}, {}
    corrections = []        # (ρz, ∂α_prev/∂θ̂) of every earlier step with a predecessor
    for row, s in R.steps():
        prev, f, phi, ws, a = _adaptive_step(R, row, s, z, subs, slack)
        if proj and s.f is None and not any(e.has(*plant.inputs) for e in s.raw_phi):
            # a last step whose drift holds earlier inputs, its φ none: φ becomes an opaque
            # term of the proof, as every other step's is, so that the plan's x' holds it (not
            # x inside the roots √(τ² + m²), which the z-coordinate rewriting
            # x_(i+1) = z_(i+1) + y_r^(i) + α_i would expand)
            s.phi = tuple(phi)
        if leak is None:        # the first step of the first chain: e1 leaks with its z
            leak = ad.leakage(R.leak_for(0), ad.Estimate(th_hat, theta, nominal, Gamma, None))
        # every step names its τ, also where w_s = 0 (τ_s = τ_{s−1}), as the textbook does
        last_tau = tau
        tau = sp.Matrix([G.define(f"tau{s.k + 1}" + sfx[ix],
                                  tau[ix] + R.rho[s.k] * ws[ix] * s.z,
                                  keep=tau[ix] != 0 or ws[ix] != 0)
                         for ix in range(p)])
        a -= (ws.T * TH)[0]
        ws_k = ws
        if proj:
            last_root = root
            root = [G.define(f"tau{s.k + 1}_root{sfx[ix]}",
                             sp.sqrt(tau[ix] ** 2 + ad.PROJECTION_SMOOTHING ** 2))
                    for ix in range(p)]
            if corrections:
                # Proj(Γτ_s) − Proj(Γτ_(s−1)) = ρ_s z_s Γ(w_s∘e_s), e_s = 1 − s⁺D⁺_s − s⁻D⁻_s
                # (D± the divided differences of g± between τ_(s−1) and τ_s, design order)
                ws_k = _proj_increment(G, ramps, ws, last_tau, tau, last_root, root,
                                       f"e{s.k + 1}", sfx)
        for zq, dq in corrections:
            a += zq * (dq * Gamma * ws_k)[0]
        if s.i:
            dth = sp.Matrix([[G.diff(prev, t) for t in th_hat]])
            if proj:    # θ̂' = Proj(Γτ_n) with τ_n replaced by τ_s
                a += (dth * _proj_rate(Gamma, ramps, tau, root))[0]
            else:
                a += (dth * Gamma * (tau - leak))[0]      # θ̂' with τ_n replaced by τ_s
            corrections.append((R.rho[s.k] * s.z, dth))
        _close(R, s, a, f, phi, alpha, rates)
        w[s.k], taus[s.k] = tuple(ws), tuple(tau)
    zs, alphas = R.ordered(z), R.ordered(alpha)
    err = sp.Matrix(theta) - TH
    V = sp.Rational(1, 2) * sp.Add(*[r * zi ** 2 for r, zi in zip(R.rho, zs)]) + \
        sp.Rational(1, 2) * (err.T * Gamma.inv() * err)[0]
    # projection with chains of length 1 only: no α holds θ̂', so the Lipschitz ramps serve
    est = ad.Estimate(th_hat, theta, nominal, Gamma, tau, bounds=R.rob.bounds, smoothness=smooth)
    law, layers = ad.update(G, R.leak_for(0), est, "theta_hat", ramps=ramps)
    return _adaptive_finish(R, "tuning_functions", zs, alphas, slack, gsubs, subs, rates,
                            th_hat, tuple(law), V,
                            dict(z=zs, alpha=alphas, w=R.ordered(w), tau=R.ordered(taus)),
                            nominal, (est,), groups=[(0, est)], layers=(layers,)), ramps


def adaptive_backstepping(plant: Plant, options: AdaptiveBacksteppingOptions) -> Design:
    """Overparameterised adaptive backstepping on every chain of a triangular plant.

    Returns
    -------
    Design
        Step k estimates the parameters its regressor w_k involves (θ̂_k, the matching
        block Γ_k of Γ): θ̂_k' = Γ_k w_k z_k, V = ½Σ(z_k² + θ̃_kᵀΓ_k⁻¹θ̃_k), V' = −Σc z².
        With projection, θ̂_k's law is C^(m_k) where the recursion differentiates it m_k
        times (:func:`projection_orders`), the Lipschitz ramps where it never does.
    """
    if options.adaptation.modification == "projection":
        orders = projection_orders(plant, options)
        return _adaptive_backstepping(plant, options, orders)
    return _adaptive_backstepping(plant, options, {})


def projection_orders(plant: Plant, options: AdaptiveBacksteppingOptions) -> dict:
    """How often the recursion differentiates each estimate's projected law, measured: a
    first derivation with every law C^n (n states: no step differentiates more often) records
    the partial derivatives the graph takes of each law's boundary layers s±_k (with respect
    to θ̂_k) and of its √(τ² + m²). Returns {step k: m_k} for the laws differentiated at all
    (C^(m_k) then suffices, m_k the highest order taken of s±_k, 0 if only τ is
    differentiated); a law never differentiated is absent (the Lipschitz ramps)."""
    with progress.labelled("measuring the laws' smoothness"):
        probe = _adaptive_backstepping(plant, options, None)
    G = probe.graph
    out = {}
    for k, layers in probe.quantities["projection_layers"].items():
        orders = []
        for up, dn, gp, *_ in layers:
            roots = [v for v in sp.sympify(gp).free_symbols
                     if G.is_intermediate(v) and v.name.rstrip("_").rstrip("0123456789")
                     .endswith("_tn")]
            for v in [up, dn] + roots:
                m = G.derivative_order(v) if G.is_intermediate(v) else None
                if m is not None:
                    orders.append(m if v in (up, dn) else 0)
        if orders:
            out[k] = max(orders)
    return out


def _adaptive_backstepping(plant: Plant, options: AdaptiveBacksteppingOptions, orders):
    """``orders``: {step: m} for the projection's smoothness (C^m; absent: the Lipschitz
    ramps), or None for the probe of :func:`projection_orders` (every law C^n)."""
    R, p, Gamma, gsubs = _adaptive_setup(plant, options, "adaptive_backstepping")
    G, theta = R.graph, R.tri.theta
    unknown = plant.unknown_parameters
    z, alpha, w, slack, subs, rates = {}, {}, {}, [], {}, {}
    est, est0, upd, ests, groups, layers = {}, {}, {}, [], [], {}
    V = sp.Integer(0)
    for row, s in R.steps():
        _, f, phi, ws_full, a = _adaptive_step(R, row, s, z, subs, slack)
        used = [ix for ix in range(p) if ws_full[ix] != 0]
        hat = tuple(sp.Symbol(f"{unknown[ix].name}_hat{s.k + 1}", real=True) for ix in used)
        for v in hat:
            G.add_base(v)
        ws = sp.Matrix([ws_full[ix] for ix in used])
        Gk = Gamma.extract(used, used)
        if used:
            TH = sp.Matrix(hat)
            a -= (ws.T * TH)[0]
            err = sp.Matrix([theta[ix] for ix in used]) - TH
            V += R.rho[s.k] * sp.Rational(1, 2) * (err.T * Gk.inv() * err)[0]
        _close(R, s, a, f, phi, alpha, rates)
        est[s.k], est0[s.k] = hat, tuple(unknown[ix].nominal for ix in used)
        upd[s.k] = ()
        if used:
            bounds = tuple(R.rob.bounds[ix] for ix in used) if R.rob.bounds else None
            k = len(R.x) if orders is None else orders.get(s.k)
            e = ad.Estimate(hat, tuple(theta[ix] for ix in used), est0[s.k], Gk, ws * s.z,
                            mu=R.rho[s.k], bounds=bounds, smoothness=k)
            law, lay = ad.update(G, R.leak_for(s.chain.index), e, f"theta_hat{s.k + 1}")
            upd[s.k] = tuple(law)
            ests.append(e)
            groups.append((s.chain.index, e))
            if lay is not None:
                layers[s.k] = lay
        R.estimate_rates.update(zip(hat, upd[s.k]))
        w[s.k] = tuple(ws)
    zs, alphas = R.ordered(z), R.ordered(alpha)
    V += sp.Rational(1, 2) * sp.Add(*[r * zi ** 2 for r, zi in zip(R.rho, zs)])
    n = len(R.x)
    return _adaptive_finish(R, "adaptive_backstepping", zs, alphas, slack, gsubs, subs, rates,
                            tuple(v for k in range(n) for v in est[k]),
                            tuple(v for k in range(n) for v in upd[k]), V,
                            dict(z=zs, alpha=alphas, w=R.ordered(w),
                                 **({"projection_layers": layers} if layers else {})),
                            tuple(v for k in range(n) for v in est0[k]), tuple(ests),
                            groups=groups, layers=tuple(layers.values()))
