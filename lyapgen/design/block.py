"""Block strict feedback: vector backstepping through square input matrices (docs/theory.md §13).

The plant is r blocks of m states each (m = number of inputs),

    x_i' = f_i(x̄_i) + G_i(x̄_i) x_{i+1},   i < r,      x_r' = f_r(x) + G_r(x) u,

with every G_i square and invertible on the domain (lyapgen refuses a G_i whose
determinant vanishes where it can find it, and states the assumption). The blocks are
found from the dynamics: the last block is the states whose equations hold the inputs,
the one before it the states whose equations hold the last block, and so on; inside a
block the states keep the order of ``states``.

With vectors z_1 = x_1 − y_r, z_i = x_i − α_{i−1} and C_i = diag(c_k) (one gain per state),

    α_1 = G_1⁻¹(−C_1 z_1 − f_1 + y_r'),
    α_i = G_i⁻¹(−C_i z_i − G_{i−1}ᵀ z_{i−1} − f_i + α̇_{i−1}),    u = α_r,

V = ½Σ|z_i|² and V' = −Σ z_iᵀC_i z_i. G_i⁻¹ is emitted as adj(G_i)/det G_i with the
determinant a named quantity. Known parameters (method ``backstepping``).

``design.weights`` (eq. 149 with vector steps, docs/theory.md §12): κ_2..κ_r, one per block after
the first, V_i = κ_i V_{i−1} + ½|z_i|², so V = Σ ρ_i|z_i|²/2 with ρ_i = Π_{j>i} κ_j, α_i cancels
κ_i G_{i−1}ᵀz_{i−1} and V' = −Σ ρ_i z_iᵀC_i z_i.

``design.damping`` (docs/theory.md §11, vector form): κ_i per block. With x' = f + δ (δ on
every state) z_i' gains Ψ_iδ, Ψ_i = ∂z_i/∂x (m × n), and v_i gets −κ_iΨ_iΨ_iᵀz_i, so
ρ_i(z_iᵀΨ_iδ − κ_i|Ψ_iᵀz_i|²) = −ρ_iκ_i|Ψ_iᵀz_i − δ/(2κ_i)|² + ρ_i|δ|²/(4κ_i) (|δ|² over the
states Ψ_i has a column for) and V' ≤ −c0V + d, c0 = min(2c_k), d = Σ_i ρ_i|δ|²/(4κ_i).

``cancellation`` stays refused: its selective mode keeps a drift term h of a scalar step when
z_i·h ≤ 0 is provable; with vector steps the drift enters through G_i⁻¹, so the kept term
z_iᵀh needs a sign of a vector inner product, which this design does not analyse.
"""
from __future__ import annotations

import sympy as sp

from .. import progress
from ..plant.model import Plant
from ..plant.model import design_error as _err
from ..plant.options import BacksteppingOptions
from . import adaptation as ad
from .gains import given_gain, later_products, step_gains
from .graph import Graph
from .result import Claim, Design, ProofPlan
from .strict_feedback import DEFAULT_C
from .structure import nonvanishing


def _names(syms) -> str:
    return ", ".join(s.name for s in syms)


def find_blocks(plant: Plant) -> list:
    """The blocks x_1 … x_r (tuples of states) of a block strict-feedback plant.

    Raises
    ------
    DesignError
        Naming the equation that breaks the block form.
    """
    x, u, dyn = plant.states, plant.inputs, plant.dynamics
    m = len(u)
    eq = dict(zip(x, dyn))
    blocks = []
    nxt = tuple(u)
    left = list(x)
    while left:
        block = tuple(s for s in left if any(eq[s].has(v) for v in nxt))
        if not block:
            chain = " ← ".join("(" + _names(b) + ")" for b in blocks)
            raise _err(plant, f"dynamics.{left[0].name}",
                       f"{_names(left)} {'is' if len(left) == 1 else 'are'} reached by no "
                       f"input through the blocks {chain}; a block strict-feedback plant is "
                       f"r blocks of {m} states")
        if len(block) != m:
            what = "inputs" if nxt == tuple(u) else f"states {_names(nxt)}"
            raise _err(plant, f"dynamics.{block[0].name}",
                       f"the {what} enter the equations of {_names(block)}: {len(block)} states, "
                       f"but a block strict-feedback plant needs square input matrices "
                       f"({m} states per block, one per input)")
        blocks.insert(0, block)
        left = [s for s in left if s not in block]
        nxt = block
    return blocks


def _decompose(plant: Plant, blocks: list):
    """(f, G) per block: f_i (tuple) and G_i (Matrix), checking the allowed dependencies."""
    x, u = plant.states, plant.inputs
    eq = dict(zip(x, plant.dynamics))
    out = []
    for i, block in enumerate(blocks):
        last = i == len(blocks) - 1
        nxt = tuple(u) if last else blocks[i + 1]
        allowed = set(s for b in blocks[: i + 1] for s in b) | set(nxt)
        if last:
            allowed |= set(x)
        rows_f, rows_G = [], []
        for s in block:
            e = eq[s]
            key = f"dynamics.{s.name}"
            extra = sorted(e.free_symbols - allowed, key=lambda v: (x.index(v) if v in x else
                                                                  len(x), v.name))
            if extra:
                raise _err(plant, key, f"{s.name}' depends on {extra[0].name}, so the plant is "
                                       f"not in block strict-feedback form: block {i + 1} "
                                       f"({_names(block)}) may use blocks 1..{i + 1} and "
                                       f"{_names(nxt)}")
            row = [sp.diff(e, v) for v in nxt]
            for v, gv in zip(nxt, row):
                if any(gv.has(w) for w in nxt):
                    raise _err(plant, key, f"{s.name}' is not affine in {_names(nxt)} (the "
                                           f"coefficient of {v.name} is {gv})")
            rows_G.append(row)
            rows_f.append(sp.expand(e - sp.Add(*[gv * v for gv, v in zip(row, nxt)])))
        G = sp.Matrix(rows_G)
        det = sp.factor(G.det())
        what = (f"det G_{i + 1} (the matrix through which {_names(nxt)} enter "
                f"{_names(block)}' )").replace(" )", ")")
        nonvanishing(plant, f"dynamics.{block[0].name}", det, what, x,
                     equation=f"G_{i + 1} = {G.tolist()}")
        out.append((tuple(rows_f), G))
    return out


def _block_weights(weights, r: int):
    """(κ per block, 1 for the first; ρ per block; Gain records weight2..weightr) from
    ``design.weights``: a flat list κ_2..κ_r, one per block after the first."""
    one = sp.Integer(1)
    kappa, gains = [one] * r, []
    if weights is not None:
        if weights.per_chain is not None:
            raise weights.error(f"block strict feedback takes one list κ_2..κ_{r} (one weight per "
                                f"block after the first, V_i = κ_i V_(i-1) + |z_i|²/2), not one "
                                f"list per chain")
        if r < 2:
            raise weights.error("weights need at least two blocks (V_i = κ_i V_(i-1) + |z_i|²/2, "
                                "i ≥ 2); the plant is one block")
        if len(weights.values) != r - 1:
            raise weights.error(f"block strict feedback with {r} blocks needs {r - 1} weights "
                                f"κ_2..κ_{r} (one per block after the first), got "
                                f"{len(weights.values)}")
        for i, v in enumerate(weights.values, 2):
            g = given_gain(f"weight{i}", v)
            gains.append(g)
            kappa[i - 1] = g.symbol
    return tuple(kappa), later_products(kappa), gains


def _block_damping(damping, r: int) -> list:
    """``design.damping`` as one gain κ_i per block (a number: the same κ for every block)."""
    if damping is None:
        return []
    if damping.uniform:
        values = [damping.values[0]] * r
    elif len(damping.values) != r:
        raise damping.error(f"damping for block strict feedback is one κ per block (the vector "
                            f"term −κ_iΨ_iΨ_iᵀz_i of step i): {r} values, got "
                            f"{len(damping.values)}")
    else:
        values = list(damping.values)
    return [given_gain(f"kappa{i + 1}", v) for i, v in enumerate(values)]


def block_backstepping(plant: Plant, options: BacksteppingOptions) -> Design:
    """Backstepping for a block strict-feedback plant with known parameters.

    Returns
    -------
    Design
        Vector z_i, α_i (module docstring); V = ½Σρ_i|z_i|², V' = −Σ ρ_i c_k z_k² (ρ = 1
        without ``weights``); with ``damping`` V' ≤ −c0V + d for x' = f + δ.
    """
    if plant.unknowns:
        th = plant.unknowns[0]
        raise _err(plant, f"parameters.{th.name}",
                   f"unknown parameter {th.name}: block strict-feedback plants are designed with "
                   "known parameters (method backstepping) in this version")
    blocks = find_blocks(plant)
    parts = _decompose(plant, blocks)
    x, u = plant.states, plant.inputs
    r, m = len(blocks), len(u)
    outputs = plant.outputs or ((plant.output,) if plant.output is not None else ())
    for y in outputs:
        if y not in blocks[0]:
            raise _err(plant, "output", f"output {y.name} is not in the first block "
                                        f"({_names(blocks[0])})")
    G = Graph(list(x))
    options.refuse("cancellation")
    gains = step_gains(options.gains, "c", len(x), DEFAULT_C)
    c = {s: gains[x.index(s)].symbol for s in x}
    kgains = _block_damping(options.damping, r)
    gains.extend(kgains)
    kap = [k.symbol for k in kgains]
    weight, rho, wgains = _block_weights(options.weights, r)
    gains.extend(wgains)
    # with damping the plant model carries δ on every state equation (x' = f + δ)
    delta = {s: sp.Symbol(f"delta_{s.name}", real=True) for s in x} if kap else {}
    psis = []               # per block: ({state v: column of Ψ_i}, z_i)
    # references: y_r, y_r', …, y_r^(r) per output (the last entry's rate past the end)
    reference, rates, rmap, yr = [], [], [], {}
    for o, y in enumerate(outputs):
        stem = "yr" if len(outputs) == 1 else f"yr{o + 1}"
        syms = [sp.Symbol(stem if k == 0 else f"{stem}_d{k}", real=True) for k in range(r + 1)]
        for v in syms:
            G.add_base(v)
        yr[y] = syms
        reference.extend(syms)
        rates.extend(syms[1:] + [sp.Symbol(f"{stem}_d{r + 1}", real=True)])
        rmap.extend((o, k) for k in range(r + 1))
    ref_rate = dict(zip(reference, rates))
    # opaque plant terms
    f, Gm = [], []
    for i, (fi, Gi) in enumerate(parts):
        f.append([G.define(f"f{x.index(s) + 1}", e) for s, e in zip(blocks[i], fi)])
        Gm.append(sp.Matrix([[G.define(f"G{i + 1}_{a + 1}{b + 1}", Gi[a, b]) for b in range(m)]
                             for a in range(m)]))
    known = {}
    for i in range(r - 1):
        X = sp.Matrix(blocks[i + 1])
        for a, s in enumerate(blocks[i]):
            known[s] = f[i][a] + (Gm[i].row(a) * X)[0]
    z, alpha, plan_rates, subs = {}, {}, {}, {}
    zb, ab = [], []
    for i, block in enumerate(blocks):
        progress.step(i + 1, len(blocks))
        if i == 0:
            zi = [G.define(f"z{x.index(s) + 1}", s - (yr[s][0] if s in yr else 0)) for s in block]
        else:
            zi = [G.define(f"z{x.index(s) + 1}", s - a) for s, a in zip(block, ab[i - 1])]
            for s, zz, a in zip(block, zi, ab[i - 1]):
                subs[s] = zz + a
        damp = _damping_terms(G, i, block, zi, ab[i - 1] if i else None, x, kap, psis)
        v = []
        for a, s in enumerate(block):
            e = -c[s] * zi[a] - f[i][a] + damp[a]
            if i == 0:
                e += yr[s][1] if s in yr else 0
            else:
                e -= weight[i] * (Gm[i - 1].col(a).T * sp.Matrix(zb[i - 1]))[0]
                prev = ab[i - 1][a]
                deps = G.deps(prev)
                e += sp.Add(*[G.diff(prev, w) * known[w] for w in x if w in deps])
                e += sp.Add(*[G.diff(prev, q) * ref_rate[q] for q in reference if q in deps])
            v.append(G.define(f"v{x.index(s) + 1}", e))
        det = G.define(f"detG{i + 1}", Gm[i].det(), keep=True)
        adj = Gm[i].adjugate()
        ai = [G.define(f"alpha{x.index(s) + 1}",
                       sp.Add(*[adj[a, b] * v[b] for b in range(m)]) / det)
              for a, s in enumerate(block)]
        nxt = sp.Matrix(blocks[i + 1]) if i < r - 1 else sp.Matrix(u)
        for a, s in enumerate(block):
            z[s], alpha[s] = zi[a], ai[a]
            plan_rates[s] = f[i][a] + (Gm[i].row(a) * nxt)[0] + delta.get(s, 0)
        zb.append(zi)
        ab.append(ai)
    zs = tuple(z[s] for s in x)
    alphas = tuple(alpha[s] for s in x)
    rho_of = {s: rho[i] for i, b in enumerate(blocks) for s in b}
    V = sp.Rational(1, 2) * sp.Add(*[rho_of[s] * z[s] ** 2 for s in x])
    V_dot = -sp.Add(*[rho_of[s] * c[s] * z[s] ** 2 for s in x])
    assumptions = tuple(f"det G_{i + 1} ≠ 0 on the domain (G_{i + 1} invertible)"
                        for i in range(r))
    text = "V' = -Σ c_k z_k²  (vector z_i, V = ½Σ|z_i|²)" if wgains == [] else \
        ("V' = -Σ ρ_i z_iᵀC_i z_i, V = ½Σ ρ_i|z_i|², ρ_i = Π_{j>i} κ_j (vector z_i; weighted, "
         "eq. 149)")
    claim = Claim(V_dot, text, assumptions=assumptions)
    bound, summary_extra = None, ()
    if kap:
        d, dslack = _damping_claim(psis, kap, rho, delta)
        half = sp.Rational(1, 2)
        lc = ad.decay_claim([(rho_of[s] * c[s], rho_of[s] * half, z[s] ** 2) for s in x], V, d)
        claim = Claim(lc.V_dot, lc.text + " (nonlinear damping, vector form)",
                      slack=tuple(lc.slack) + dslack, assumptions=assumptions)
        bound = lc.d / lc.c0
        summary_extra = (f"nonlinear damping: V' ≤ -c0 V + d with c0 = {lc.c0}, d = {lc.d}; "
                         f"ultimate bound V ≤ d/c0",)
    keep = [zk for zk in zs if G.is_intermediate(zk)]
    keep += [v for fi in f for v in fi if G.is_intermediate(v)]
    keep += [v for Gi in Gm for v in Gi if G.is_intermediate(v)]
    plan = ProofPlan(rates=plan_rates, subs=subs, keep=tuple(keep),
                     keep_derivatives_of=tuple(a for a in alphas if G.is_intermediate(a)),
                     description="exact symbolic identity in the block z-coordinates "
                                 "(x_{i+1} = z_{i+1} + α_i; G_i entries and partial derivatives "
                                 "kept as symbols, G_i⁻¹ = adj G_i / det G_i)")
    control = tuple(ab[-1])
    summary = tuple(f"block {i + 1}: ({_names(b)})" for i, b in enumerate(blocks)) + \
        tuple(f"G_{i + 1} = {p[1].tolist()}" for i, p in enumerate(parts)) + summary_extra
    dsyms = tuple(delta[s] for s in x) if delta else ()
    return Design(
        method="backstepping", plant=plant, states=x, inputs=u, controller_states=(), xi0=(),
        reference=tuple(reference), reference_rates=tuple(rates), reference_map=tuple(rmap),
        parameters=(), gains=tuple(gains), graph=G, control=control, xi_dot=(), lyapunov=V,
        claim=claim, plant_rhs=tuple(e + delta.get(s, 0) for s, e in zip(x, plant.dynamics)),
        quantities={"z": zs, "alpha": alphas}, proof_plan=plan, summary=summary,
        ultimate_bound=bound, uncertain=dsyms,
        disturbance_map=tuple((dk, k) for k, dk in enumerate(dsyms)))


def _damping_terms(G, i, block, zi, prev, x, kap, psis) -> list:
    """−κ_iΨ_iΨ_iᵀz_i, row by row (zeros without damping). Ψ_i = ∂z_i/∂x: row a is
    e_(s_a) − ∂α_(i−1,a)/∂x over the states α_(i−1) depends on; (Ψ_iᵀz_i)_v is named
    ``psiz<i>_<v>`` once per state v with a column."""
    m = len(block)
    if not kap:
        return [sp.Integer(0)] * m
    cols: dict = {}                         # state v -> column (Ψ_i[a, v])_a
    for a, s in enumerate(block):
        cols.setdefault(s, [sp.Integer(0)] * m)[a] += 1
        if prev is not None:
            deps = G.deps(prev[a])
            for w in x:
                if w in deps:
                    cols.setdefault(w, [sp.Integer(0)] * m)[a] -= G.diff(prev[a], w)
    order = [w for w in x if w in cols]
    psis.append(({w: cols[w] for w in order}, zi))
    y = {w: G.define(f"psiz{i + 1}_{w.name}", sp.Add(*[q * za for q, za in zip(cols[w], zi)]))
         for w in order}
    return [-kap[i] * sp.Add(*[cols[w][a] * y[w] for w in order]) for a in range(m)]


def _damping_claim(psis, kap, rho, delta):
    """(d, slack): ρ_i(z_iᵀΨ_iδ − κ_i|Ψ_iᵀz_i|²) = −ρ_iκ_iΣ_v((Ψ_iᵀz_i)_v − δ_v/(2κ_i))² +
    ρ_iΣ_v δ_v²/(4κ_i), v over the states with a column in Ψ_i."""
    return ad.damping_squares(
        (rho[i], kap[i],
         [(sp.Add(*[q * za for q, za in zip(col, zi)]), delta[v]) for v, col in cols.items()],
         f"−κ{i + 1}|Ψ{i + 1}ᵀz{i + 1} − δ/(2κ{i + 1})|² ≤ 0 (completing the square of the "
         f"vector damping term of block {i + 1})")
        for i, (cols, zi) in enumerate(psis))
