"""Batch runs: many initial conditions (and optionally true parameters) at once.

Draws (``draw_batch``): member i starts at x0 + w ⊙ U_i with U_i uniform in
[−1, 1]^n and w_j = max(``SPREAD_ABS``, ``SPREAD_REL`` · |x0_j|), i.e. each state
within ±0.5 of its nominal value, or ±50 % where that is larger. ξ0 is the
nominal one (the controller does not know where the plant starts). With
``vary_parameters = p`` each true parameter is also scaled by 1 + p·U,
U uniform in [−1, 1] (so it keeps its sign for p < 1). The generator is
``numpy.random.default_rng(seed)``.
"""
from __future__ import annotations

import sys

import numpy as np

from .checks import metrics
from .core import Setup
from .integrate import Progress
from .run import Run, simulate

SPREAD_ABS = 0.5
SPREAD_REL = 0.5


def draw_batch(setup: Setup, n: int, seed: int = 0, vary_parameters: float = 0.0):
    rng = np.random.default_rng(seed)
    w = np.maximum(SPREAD_ABS, SPREAD_REL * np.abs(setup.x0))
    x0 = setup.x0 + w * rng.uniform(-1.0, 1.0, size=(n, setup.n))
    theta = np.broadcast_to(setup.theta, (n, len(setup.theta))).copy()
    if vary_parameters:
        theta = theta * (1 + vary_parameters * rng.uniform(-1.0, 1.0, size=theta.shape))
    return x0, theta


def run_batch(setup: Setup, n: int, seed: int = 0, vary_parameters: float = 0.0,
              progress: bool = True, method=None) -> Run:
    """The batch; by default through the compiled closed loop (:mod:`.compiled`) — or,
    with no C compiler, the NumPy integrators, with a note on stderr — the NumPy
    integrators when ``method`` names one ("dopri45", "rk4", "solve_ivp")."""
    x0, theta = draw_batch(setup, n, seed, vary_parameters)
    prog = Progress(f"batch of {n}", enabled=progress)
    if method in (None, "compiled"):
        from ..codegen.cbuild import CompilerMissing, compiler
        try:
            compiler("the compiled closed loop")
        except CompilerMissing as exc:
            if method == "compiled":
                raise
            # the fallback: the NumPy integrators, same checks, slower
            print(f"lyapgen: note: {exc} The batch runs on the NumPy integrator instead "
                  "(same checks, slower).", file=sys.stderr)
            return simulate(setup, x0, theta, progress=prog)
        from .compiled import simulate_compiled
        return simulate_compiled(setup, x0, theta, progress=prog)
    return simulate(setup, x0, theta, method=method, progress=prog)


def summary(run: Run, worst: int = 5) -> tuple:
    """(ok, lines): pass counts per check and a table of the worst members."""
    m = metrics(run)
    N = run.N
    tol = f", rtol {run.solution.rtol:g}, atol {run.solution.atol:g}" if run.solution.rtol else ""
    lines = [f"batch: {N} members, {run.solution.method}" + tol
             + f", {run.solution.wall:.1f} s wall, {run.solution.cpu:.1f} s CPU, "
             f"{run.solution.evaluations} batched evaluations"]
    all_ok = m.member_passed
    for name, ok in m.passed.items():
        bad = m.failed[name]
        und = int(np.sum(~ok & ~bad))
        mark = "FAIL" if bad.any() else "pass" if ok.all() else "undecided"
        lines.append(f"  [{mark}] {name}: {int(ok.sum())}/{N} members pass"
                     + (f", {int(bad.sum())} fail, {und} undecided (stopped early)" if und else ""))
    # badness score: how far past its threshold each member gets, worst check first
    with np.errstate(divide="ignore", invalid="ignore"):
        score = np.nan_to_num(np.maximum.reduce([
            m.v_rise / m.v_tol,
            m.final_error / m.band if run.setup.ultimate_bound is None else m.v_final / m.band,
            m.peak_u / 1e6,
        ]), nan=np.inf, posinf=np.inf)
    score = np.where(all_ok, score, np.inf)
    order = np.argsort(-score, kind="stable")[:min(worst, N)]
    names = run.setup.state_names
    head = (f"  {'member':>6}  {'x0 (' + ', '.join(names) + ')':<30} {'final err':>10} "
            f"{'settling':>9} {'V rise/tol':>10} {'max |u|':>10}  status")
    lines.append(f"  worst {len(order)} members:")
    lines.append(head)
    for i in order:
        x0 = ", ".join(f"{v:+.3f}" for v in run.x0[i])
        failed = [k for k, bad in m.failed.items() if bad[i]]
        status = ("FAIL: " + ", ".join(failed) if failed
                  else "undecided" if not all_ok[i] else "ok")
        if run.solution.message[i]:
            status += f" ({run.solution.message[i]})"
        st = f"{m.settling[i]:.3g}" if np.isfinite(m.settling[i]) else "never"
        lines.append(f"  {i:>6}  {x0:<30} {m.final_error[i]:>10.3g} {st:>9} "
                     f"{m.v_rise[i] / m.v_tol[i]:>10.3g} {m.peak_u[i]:>10.4g}  {status}")
    return bool(all_ok.all()), lines
