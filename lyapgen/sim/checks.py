"""Closed-loop checks a user can read: each has a name, pass/fail and its figure.

Two kinds (docs/plant-file.md §1, docs/cli.md §5). **Claim checks** decide the exit status: the
integration reached t_final, the signals are finite and bounded, and V is non-increasing (or,
for a design with an ultimate bound, V ends inside it). **Performance figures** — final error,
settling time, peak control — are always printed, and pass or fail only where the plant file's
``simulation.checks`` sets a limit (``final_error``, ``settle_by``, ``max_control``;
``settle_band`` sets the band); otherwise they are printed as ``[info]``.

Where the simulation applies a ``simulation.disturbance`` that the design's claim does not
cover (every claim V' = −W assumes the nominal plant), the V check is printed as
``[info]`` with that reason instead of being judged (:func:`claim_covers_disturbance` is
the place where a claim that bounds the disturbance's effect says so).

Thresholds (module constants, so a reader can find them):

* band: |e| ≤ ``settle_band`` · max(1, |e(0)|) (default ``FINAL_BAND``, the usual 2 %,
  relative to the initial error when that exceeds 1); for designs with an ultimate
  bound, V ≤ the bound.
* final error: max |e| over the last 5 % of the horizon (the compiled loop reduces the
  same figure).
* settling time: the first time after which |e| stays inside the band (V inside
  the bound).
* V non-increasing: the largest rise of V above its running minimum (above
  max(running minimum, bound) for ultimately bounded designs, whose V need only
  decrease outside the ball) must be ≤ ``V_RISE_TOL`` · max(V(0), 1e-12)
  (``V_RISE_TOL_FIXED`` for fixed-step runs of discontinuous laws, whose
  chattering at the switching surface moves V by O(step)).
* finite and bounded: every state, controller state and control is finite, every
  state and controller state is at most ``BOUND`` in magnitude, and the integration
  reached t_final. (A large |u| alone is no blow-up: u is a continuous function of x, ξ
  and r, bounded while they are; its size is the performance figure below.)
* peak control effort: max |u| over the run (the output grid and, for solve_ivp, every
  accepted step of the integrator).
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from .run import Run

FINAL_BAND = 0.02
# the compiled loop's (sim/compiled.py, sweep) settling heuristic: settled before this
# fraction of the horizon; the nominal run's checks use simulation.checks.settle_by instead
SETTLE_BY = 0.9
V_RISE_TOL = 1e-5
V_RISE_TOL_FIXED = 1e-3
BOUND = 1e6


@dataclass(frozen=True)
class SimCheck:
    """One line of the simulation report. ``info``: a figure that decides nothing (no
    limit is set for it, or the claim it would test does not apply); ``passed`` is then
    True and the line reads ``[info]``."""

    name: str
    passed: bool
    figure: str
    info: bool = False

    def line(self) -> str:
        mark = "info" if self.info else ("pass" if self.passed else "FAIL")
        return f"[{mark}] {self.name}: {self.figure}"


def claim_covers_disturbance(setup) -> bool:
    """Whether the design's claim holds with the simulation block's disturbance applied.

    With no disturbance every claim applies. Lyapunov redesign proves its claim for the
    matched δ(x, t) (a single expression, entering as u + δ). Every other claim is
    V' = −W for the nominal plant: it does not cover a disturbance.
    """
    spec = setup.design.plant.simulation
    dist = None if spec is None else spec.disturbance
    if dist is None:
        return True
    if getattr(setup.design, "disturbance_map", None):
        return True        # a robust design's claim (ultimate bound) accounts for it
    return bool(setup.design.uncertain) and not isinstance(dist, dict)


def specs(setup) -> dict:
    """``simulation.checks`` of the plant file (keys settle_band, settle_by, final_error,
    max_control), as floats; absent keys are absent."""
    spec = setup.design.plant.simulation
    found = getattr(spec, "checks", None) or {}
    return {k: float(v) for k, v in found.items() if v is not None}


@dataclass
class Metrics:
    """Per-member figures of a run, arrays of shape (N,)."""

    completed: np.ndarray
    finite: np.ndarray
    peak_state: np.ndarray
    peak_xi: np.ndarray
    peak_u: np.ndarray
    final_error: np.ndarray
    band: np.ndarray
    settling: np.ndarray           # nan: never settled
    v_rise: np.ndarray
    v_tol: np.ndarray
    v0: np.ndarray
    v_final: np.ndarray
    passed: dict                   # check name -> (N,) bool


def _peak(a):
    with np.errstate(invalid="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)       # all-NaN members
        if a.shape[-1] == 0:
            return np.zeros(a.shape[0])
        return np.nanmax(np.abs(a), axis=(1, 2))


def metrics(run: Run) -> Metrics:
    s = run.setup
    t = run.t
    N = run.N
    completed = ~run.failed
    arrays = (run.x, run.xi, run.u)
    finite = completed & np.all([np.all(np.isfinite(a), axis=(1, 2)) for a in arrays], axis=0)
    finite &= np.all(np.isfinite(run.V), axis=1)
    peak_x, peak_xi, peak_u = _peak(run.x), _peak(run.xi), _peak(run.u)
    if run.peak_u_steps is not None and run.peak_u_steps.size:
        with np.errstate(invalid="ignore"):
            peak_u = np.fmax(peak_u, run.peak_u_steps.max(axis=1))
    limits = specs(s)
    bounded = finite & (peak_x <= BOUND) & (peak_xi <= BOUND)

    V = run.V
    bound = s.ultimate_bound
    with np.errstate(invalid="ignore"):
        runmin = np.minimum.accumulate(np.where(np.isfinite(V), V, np.inf), axis=1)
        floor = runmin if bound is None else np.maximum(runmin, bound)
        rise = np.max(np.where(np.isfinite(V), V - floor, -np.inf), axis=1)
    rise = np.maximum(rise, 0.0)
    v0 = V[:, 0]
    rel = V_RISE_TOL_FIXED if s.design.discontinuous else V_RISE_TOL
    v_tol = rel * np.maximum(np.abs(v0), 1e-12)
    v_ok = finite & (rise <= v_tol)

    e = run.error
    if bound is None:
        rel_band = limits.get("settle_band", FINAL_BAND)
        band = rel_band * np.maximum(1.0, np.nan_to_num(np.abs(e[:, 0]), nan=1.0))
        inside = np.abs(e) <= band[:, None]
    else:
        band = np.full(N, bound * (1 + 1e-3))
        inside = V <= band[:, None]
    # max |e| over the last 5 % of the horizon (the compiled loop reduces the same figure);
    # np.max propagates NaN
    tail = t >= t[-1] - 0.05 * (t[-1] - t[0])
    final_e = np.max(np.abs(e[:, tail]), axis=1)
    if bound is not None:
        final_ok = finite & inside[:, -1]
    else:
        final_ok = finite & (final_e <= limits.get("final_error", np.inf))
    # settling: first sample after the last one outside the band
    outside = ~inside
    last_out = np.where(outside.any(axis=1), t.size - 1 - np.argmax(outside[:, ::-1], axis=1), -1)
    settling = np.where(last_out < 0, t[0], np.where(last_out >= t.size - 1, np.nan,
                                                     t[np.minimum(last_out + 1, t.size - 1)]))
    settle_ok = finite & np.isfinite(settling) & (settling <= limits.get("settle_by", np.inf))
    # only the checks that decide: the claim checks, and the performance figures that
    # simulation.checks gives a limit
    passed = {"integration": completed, "finite and bounded": bounded}
    if claim_covers_disturbance(s):
        passed["V non-increasing"] = v_ok
        if bound is not None:
            passed["final error"] = final_ok
    if bound is None and "final_error" in limits:
        passed["final error"] = final_ok
    if "settle_by" in limits:
        passed["settling time"] = settle_ok
    if "max_control" in limits:
        passed["peak control effort"] = finite & (peak_u <= limits["max_control"])
    return Metrics(completed, finite, peak_x, peak_xi, peak_u, final_e, band, settling, rise,
                   v_tol, v0, V[:, -1], passed)


def checks(run: Run) -> list:
    """The checks of a single-member run, in the order they are printed."""
    if run.N != 1:
        raise ValueError("checks() takes one member; use metrics() for a batch")
    m = metrics(run)
    s = run.setup
    p = {k: bool(v[0]) for k, v in m.passed.items()}
    sol = run.solution
    out = []
    if p["integration"]:
        steps = f"{int(sol.steps[0])} steps, " if sol.steps[0] >= 0 else ""
        out.append(SimCheck("integration", True, f"{sol.method} reached t = {run.t[-1]:g} "
                         f"({steps}{sol.evaluations} evaluations, {sol.wall:.2g} s)"))
    else:
        out.append(SimCheck("integration", False, sol.message[0] or "did not reach t_final"))
    fig = (f"max |x| = {m.peak_state[0]:.4g}, max |xi| = {m.peak_xi[0]:.4g}, "
           f"max |u| = {m.peak_u[0]:.4g} (limit {BOUND:g})")
    if not m.finite[0]:
        fig = "non-finite values: " + fig
    out.append(SimCheck("finite and bounded", p["finite and bounded"], fig))
    lim = specs(s)

    def judged(name, figure, limit_text=None):
        """A performance figure: pass/FAIL where simulation.checks limits it, else info."""
        if name in p:
            return SimCheck(name, p[name], figure + (f"; {limit_text}" if limit_text else ""))
        return SimCheck(name, True, figure, info=True)

    where = "" if s.ultimate_bound is None else \
        f" while V > {s.ultimate_bound:.4g} (ultimate bound)"
    vfig = (f"largest rise {m.v_rise[0]:.3g}{where} (tolerance {m.v_tol[0]:.3g}); "
            f"V from {m.v0[0]:.4g} to {m.v_final[0]:.4g}")
    if claim_covers_disturbance(s):
        out.append(SimCheck("V non-increasing", p["V non-increasing"], vfig))
    else:
        out.append(SimCheck("V non-increasing", True, "not judged: the claim assumes no "
                            "disturbance and simulation.disturbance is applied; " + vfig,
                            info=True))
    last = f"at t = {run.t[-1]:g}"
    if s.ultimate_bound is None:
        out.append(judged("final error", f"{run.error_label} = {m.final_error[0]:.3g} ({last})",
                          f"limit {lim['final_error']:g} (simulation.checks.final_error)"
                          if "final_error" in lim else None))
        band = f"|e| ≤ {m.band[0]:.3g}"
    else:
        fig = (f"V = {m.v_final[0]:.4g} at t = {run.t[-1]:g} (ultimate bound "
               f"{s.ultimate_bound:.4g}); {run.error_label} = {m.final_error[0]:.3g} ({last})")
        if "final error" in p:
            out.append(SimCheck("final error", p["final error"], fig))
        else:
            out.append(SimCheck("final error", True, fig, info=True))
        band = f"V ≤ {m.band[0]:.4g}"
    st = m.settling[0]
    out.append(judged("settling time",
                      (f"{st:.3g} s ({band} from then on)" if np.isfinite(st)
                       else f"never settled ({band})"),
                      f"must settle by {lim['settle_by']:g} s (simulation.checks.settle_by)"
                      if "settle_by" in lim else None))
    u_peaks = np.nanmax(np.abs(run.u[0]), axis=0) if run.u.shape[-1] else np.zeros(0)
    if run.peak_u_steps is not None:
        u_peaks = np.fmax(u_peaks, run.peak_u_steps[0])
    per = ", ".join(f"{n} {v:.4g}" for n, v in zip(s.input_names, u_peaks))
    out.append(judged("peak control effort", f"max |u| = {m.peak_u[0]:.4g} over the "
                      f"output grid and the integrator's steps ({per})",
                      f"limit {lim['max_control']:g} (simulation.checks.max_control)"
                      if "max_control" in lim else None))
    return out
