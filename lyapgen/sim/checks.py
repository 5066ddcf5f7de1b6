"""Closed-loop checks a user can read: each has a name, pass/fail and its figure.

Thresholds (module constants, so a reader can find them):

* final error: |e(t_final)| ≤ ``FINAL_BAND`` · max(1, |e(0)|) (the usual 2 % band,
  relative to the initial error when that exceeds 1). For designs with
  an ultimate bound the claim is about V, so the check is V(t_final) ≤ the bound.
* settling time: the first time after which |e| stays inside that band (V inside
  the bound); it must come before ``SETTLE_BY`` · t_final, i.e. the loop stayed
  settled over the last part of the horizon.
* V non-increasing: the largest rise of V above its running minimum (above
  max(running minimum, bound) for ultimately bounded designs, whose V need only
  decrease outside the ball) must be ≤ ``V_RISE_TOL`` · max(V(0), 1e-12)
  (``V_RISE_TOL_FIXED`` for fixed-step runs of discontinuous laws, whose
  chattering at the switching surface moves V by O(step)).
* finite and bounded: every state, controller state and control is finite and
  at most ``BOUND`` in magnitude; the integration reached t_final.
* peak control effort: max |u| over the run, ≤ ``BOUND``.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from .run import Run

FINAL_BAND = 0.02
SETTLE_BY = 0.9
V_RISE_TOL = 1e-5
V_RISE_TOL_FIXED = 1e-3
BOUND = 1e6


@dataclass(frozen=True)
class SimCheck:
    name: str
    passed: bool
    figure: str

    def line(self) -> str:
        return f"[{'pass' if self.passed else 'FAIL'}] {self.name}: {self.figure}"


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
    bounded = finite & (peak_x <= BOUND) & (peak_xi <= BOUND) & (peak_u <= BOUND)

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
        band = FINAL_BAND * np.maximum(1.0, np.nan_to_num(np.abs(e[:, 0]), nan=1.0))
        inside = np.abs(e) <= band[:, None]
    else:
        band = np.full(N, bound * (1 + 1e-3))
        inside = V <= band[:, None]
    final_e = np.abs(e[:, -1])
    final_ok = finite & (inside[:, -1])
    # settling: first sample after the last one outside the band
    outside = ~inside
    last_out = np.where(outside.any(axis=1), t.size - 1 - np.argmax(outside[:, ::-1], axis=1), -1)
    settling = np.where(last_out < 0, t[0], np.where(last_out >= t.size - 1, np.nan,
                                                     t[np.minimum(last_out + 1, t.size - 1)]))
    settle_ok = finite & np.isfinite(settling) & (settling <= SETTLE_BY * t[-1])
    passed = {
        "integration": completed,
        "finite and bounded": bounded,
        "V non-increasing": v_ok,
        "final error": final_ok,
        "settling time": settle_ok,
        "peak control effort": finite & (peak_u <= BOUND),
    }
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
    where = "" if s.ultimate_bound is None else \
        f" while V > {s.ultimate_bound:.4g} (ultimate bound)"
    out.append(SimCheck("V non-increasing", p["V non-increasing"],
                     f"largest rise {m.v_rise[0]:.3g}{where} (tolerance {m.v_tol[0]:.3g}); "
                     f"V from {m.v0[0]:.4g} to {m.v_final[0]:.4g}"))
    if s.ultimate_bound is None:
        out.append(SimCheck("final error", p["final error"],
                         f"{run.error_label} = {m.final_error[0]:.3g} at t = {run.t[-1]:g} "
                         f"(band {m.band[0]:.3g})"))
        band = f"|e| ≤ {m.band[0]:.3g}"
    else:
        out.append(SimCheck("final error", p["final error"],
                         f"V = {m.v_final[0]:.4g} at t = {run.t[-1]:g} (ultimate bound "
                         f"{s.ultimate_bound:.4g}); {run.error_label} = {m.final_error[0]:.3g}"))
        band = f"V ≤ {m.band[0]:.4g}"
    st = m.settling[0]
    out.append(SimCheck("settling time", p["settling time"],
                     (f"{st:.3g} s ({band} from then on; must settle by "
                      f"{SETTLE_BY * run.t[-1]:g} s)"
                      if np.isfinite(st) else f"never settled ({band})")))
    u_peaks = np.nanmax(np.abs(run.u[0]), axis=0) if run.u.shape[-1] else np.zeros(0)
    per = ", ".join(f"{n} {v:.4g}" for n, v in zip(s.input_names, u_peaks))
    out.append(SimCheck("peak control effort", p["peak control effort"],
                     f"max |u| = {m.peak_u[0]:.4g} ({per})"))
    return out
