"""Integrators for a batch of closed loops that advance together.

``fun(t, Y, members)`` is the right-hand side of the whole batch: ``t`` has shape
``(k,)``, ``Y`` shape ``(k, d)``, and ``members`` holds the indices (into the full
batch) of the ``k`` rows, so per-member data (true parameters) can be picked.
It returns ``Y'`` with shape ``(k, d)``.

* :func:`dopri45` — Dormand–Prince 5(4), the tableau, error estimate, step
  control and dense output of SciPy's ``RK45``, but **each member has its own
  time, step size and accept/reject decision**. A stage evaluates the right-hand
  side once, on the ``(k, d)`` array of the members still running. Stacking the
  batch into one ``solve_ivp`` system would instead let the worst member set one
  step size and one error norm for all.
* :func:`rk4_fixed` — classical RK4 with a fixed step, for discontinuous laws
  (``sign``), where error control only chases the switching surface.
* :func:`solve_single` — one member through ``scipy.integrate.solve_ivp``.

All three return a :class:`BatchSolution` sampled on a common ``t_eval`` and say,
per member, whether it failed and why: nothing fails silently.
"""
from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np

# Dormand–Prince 5(4), as in scipy.integrate.RK45.
_C = np.array([0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1])
_A = [
    [],
    [1 / 5],
    [3 / 40, 9 / 40],
    [44 / 45, -56 / 15, 32 / 9],
    [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729],
    [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656],
]
_B = np.array([35 / 384, 0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84])
_E = np.array([-71 / 57600, 0, 71 / 16695, -71 / 1920, 17253 / 339200, -22 / 525, 1 / 40])
_P = np.array([
    [1, -8048581381 / 2820520608, 8663915743 / 2820520608, -12715105075 / 11282082432],
    [0, 0, 0, 0],
    [0, 131558114200 / 32700410799, -68118460800 / 10900136933, 87487479700 / 32700410799],
    [0, -1754552775 / 470086768, 14199869525 / 1410260304, -10690763975 / 1880347072],
    [0, 127303824393 / 49829197408, -318862633887 / 49829197408, 701980252875 / 199316789632],
    [0, -282668133 / 205662961, 2019193451 / 616988883, -1453857185 / 822651844],
    [0, 40617522 / 29380423, -110615467 / 29380423, 69997945 / 29380423],
])
_SAFETY, _MIN_FACTOR, _MAX_FACTOR = 0.9, 0.2, 10.0
_EXPONENT = -1 / 5

RUNNING, DONE, FAILED = 0, 1, -1


@dataclass
class BatchSolution:
    """Trajectories of a batch on a common time grid.

    ``y[i, j]`` is member i at ``t[j]``; rows of failed members are NaN from the
    first sample they did not reach. ``message[i]`` is "" for a member that
    reached the end.
    """

    t: np.ndarray                 # (T,)
    y: np.ndarray                 # (N, T, d)
    failed: np.ndarray            # (N,) bool
    message: list
    steps: np.ndarray             # (N,) accepted steps
    rejected: np.ndarray          # (N,) rejected steps
    evaluations: int              # right-hand-side calls (each on a whole active set)
    method: str
    rtol: Optional[float] = None
    atol: Optional[float] = None
    wall: float = 0.0
    cpu: float = 0.0
    extra: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return not bool(self.failed.any())


def _rms(a: np.ndarray) -> np.ndarray:
    return np.sqrt(np.mean(a * a, axis=-1))


class Progress:
    """A progress line on stderr for long batch runs.

    On a TTY the line is redrawn in place; otherwise a line is written every
    ``every`` seconds, so short runs and logs stay quiet. ``enabled=False``
    silences it.
    """

    def __init__(self, label: str, enabled: bool = True, stream=None, every: float = 10.0):
        self.stream = stream if stream is not None else sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.enabled = enabled
        self.label = label
        self.every = every
        self.start = time.monotonic()
        self.last = self.start
        self.shown = False

    def update(self, fraction: float, note: str = "") -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        if self.tty:
            if now - self.last < 0.2 and fraction < 1:
                return
            bar = "#" * int(30 * fraction)
            self.stream.write(f"\r{self.label} [{bar:<30}] {100 * fraction:5.1f}% "
                              f"{now - self.start:6.1f}s {note}   ")
            self.stream.flush()
            self.shown = True
            self.last = now
        elif now - self.last >= self.every:
            self.stream.write(f"{self.label}: {100 * fraction:5.1f}% after {now - self.start:.0f}s "
                              f"{note}\n")
            self.stream.flush()
            self.last = now

    def close(self) -> None:
        if self.shown and self.tty:
            self.stream.write("\n")
            self.stream.flush()


def dopri45(fun: Callable, t0: float, t_final: float, Y0: np.ndarray, t_eval: np.ndarray, *,
            rtol: float = 1e-7, atol: float = 1e-9, max_step: float = math.inf,
            max_steps: int = 200_000, progress: Optional[Progress] = None) -> BatchSolution:
    """Integrate every row of ``Y0`` from ``t0`` to ``t_final`` with per-member
    Dormand–Prince 5(4) error control (SciPy's ``RK45`` rules, member by member).

    A member fails — and stops, leaving NaN in its remaining samples — when its
    step size falls below the floating-point spacing of its time, when it takes
    more than ``max_steps`` accepted steps, or when its state stops being finite
    and no step size can make it finite again.
    """
    wall0, cpu0 = time.perf_counter(), time.process_time()
    Y0 = np.array(Y0, dtype=float)
    N, d = Y0.shape
    t_eval = np.asarray(t_eval, dtype=float)
    T = len(t_eval)
    out = np.full((N, T, d), np.nan)
    t = np.full(N, float(t0))
    y = Y0.copy()
    status = np.zeros(N, dtype=int)
    message = [""] * N
    steps = np.zeros(N, dtype=int)
    rejected = np.zeros(N, dtype=int)
    prev_rejected = np.zeros(N, dtype=bool)
    nxt = np.zeros(N, dtype=int)
    evals = 0
    t0, t_final = float(t0), float(t_final)
    span = t_final - t0

    def fail(idx, why):
        for i in np.atleast_1d(idx):
            status[i] = FAILED
            message[i] = why + f" at t = {t[i]:.6g}"

    all_idx = np.arange(N)
    # samples at t0
    at0 = t_eval <= t0
    if at0.any():
        out[:, at0, :] = Y0[:, None, :]
        nxt[:] = int(at0.sum())

    f = np.asarray(fun(t.copy(), y, all_idx), dtype=float)
    evals += 1
    bad = ~np.all(np.isfinite(f), axis=1) | ~np.all(np.isfinite(y), axis=1)
    if bad.any():
        fail(all_idx[bad], "non-finite right-hand side at the initial state")

    # initial step, as scipy's select_initial_step, member by member
    h = np.full(N, min(max_step, span), dtype=float)
    ok = status == RUNNING
    if ok.any():
        idx = all_idx[ok]
        scale = atol + np.abs(y[idx]) * rtol
        d0 = _rms(y[idx] / scale)
        d1 = _rms(f[idx] / scale)
        h0 = np.where((d0 < 1e-5) | (d1 < 1e-5), 1e-6, 0.01 * d0 / np.maximum(d1, 1e-300))
        h0 = np.minimum(h0, span)
        y1 = y[idx] + h0[:, None] * f[idx]
        f1 = np.asarray(fun(t[idx] + h0, y1, idx), dtype=float)
        evals += 1
        d2 = _rms((f1 - f[idx]) / scale) / h0
        dm = np.maximum(d1, d2)
        with np.errstate(divide="ignore", invalid="ignore"):
            h1 = np.where(dm <= 1e-15, np.maximum(1e-6, h0 * 1e-3), (0.01 / dm) ** (1 / 5))
        h1 = np.where(np.isfinite(h1), h1, h0)
        h[idx] = np.minimum(np.minimum(100 * h0, h1), max_step)

    K = np.empty((7, N, d))
    while True:
        act = np.flatnonzero(status == RUNNING)
        if act.size == 0:
            break
        ta, ya, fa = t[act], y[act], f[act]
        ha = np.minimum(h[act], t_final - ta)
        min_h = 10 * np.abs(np.nextafter(ta, np.inf) - ta)
        tiny = ha < min_h
        if tiny.any():
            fail(act[tiny], "step size fell below the floating-point spacing of t")
            keep = ~tiny
            act, ta, ya, fa, ha = act[keep], ta[keep], ya[keep], fa[keep], ha[keep]
            if act.size == 0:
                continue
        k = act.size
        Ks = K[:, :k, :]
        Ks[0] = fa
        hcol = ha[:, None]
        with np.errstate(all="ignore"):
            for s in range(1, 6):
                dy = sum(a * Ks[j] for j, a in enumerate(_A[s]) if a != 0)
                Ks[s] = fun(ta + _C[s] * ha, ya + hcol * dy, act)
            y_new = ya + hcol * np.tensordot(_B, Ks[:6], axes=(0, 0))
            t_new = ta + ha
            Ks[6] = fun(t_new, y_new, act)
            evals += 6
            err = hcol * np.tensordot(_E, Ks, axes=(0, 0))
            scale = atol + np.maximum(np.abs(ya), np.abs(y_new)) * rtol
            norm = _rms(err / scale)
        finite = np.isfinite(norm) & np.all(np.isfinite(Ks[6]), axis=1)
        norm = np.where(finite, norm, np.inf)
        acc = norm < 1
        with np.errstate(divide="ignore"):
            grow = np.where(norm == 0, _MAX_FACTOR,
                            np.minimum(_MAX_FACTOR, _SAFETY * norm ** _EXPONENT))
            shrink = np.where(np.isfinite(norm),
                              np.maximum(_MIN_FACTOR, _SAFETY * norm ** _EXPONENT), _MIN_FACTOR)
        grow = np.where(prev_rejected[act], np.minimum(1.0, grow), grow)
        h_next = np.where(acc, ha * grow, ha * shrink)
        h[act] = np.minimum(h_next, max_step)
        prev_rejected[act] = ~acc
        rejected[act] += ~acc

        if acc.any():
            ia = act[acc]
            sel = np.flatnonzero(acc)
            t_old = ta[sel]
            y_old = ya[sel]
            hs = ha[sel]
            tn = t_new[sel]
            # dense output: y(t_old + s h) = y_old + h Σ_j Q_j s^(j+1)
            Q = None
            while True:
                j = nxt[ia]
                has = j < T
                tj = np.where(has, t_eval[np.minimum(j, T - 1)], np.inf)
                want = has & (tj <= tn + 1e-12 * max(1.0, abs(t_final)))
                if not want.any():
                    break
                if Q is None:
                    Q = np.einsum("skd,sp->kdp", Ks[:, sel, :], _P)   # (m, d, 4)
                w = np.flatnonzero(want)
                sig = (tj[w] - t_old[w]) / hs[w]
                pw = np.cumprod(np.repeat(sig[:, None], 4, axis=1), axis=1)   # s, s², s³, s⁴
                out[ia[w], j[w], :] = y_old[w] + hs[w, None] * np.einsum("kdp,kp->kd", Q[w], pw)
                nxt[ia[w]] += 1
            t[ia] = tn
            y[ia] = y_new[sel]
            f[ia] = Ks[6][sel]
            steps[ia] += 1
            done = ia[tn >= t_final]
            status[done] = DONE
            t[done] = t_final
            over = ia[(steps[ia] >= max_steps) & (status[ia] == RUNNING)]
            if over.size:
                fail(over, f"more than {max_steps} steps")
        if progress is not None:
            progress.update(float(np.mean((t - t0) / span)),
                            f"{int((status == RUNNING).sum())} running")
    if progress is not None:
        progress.close()
    failed = status == FAILED
    return BatchSolution(t_eval, out, failed, message, steps, rejected, evals, "dopri45",
                         rtol, atol, time.perf_counter() - wall0, time.process_time() - cpu0)


def rk4_fixed(fun: Callable, t0: float, t_final: float, Y0: np.ndarray, t_eval: np.ndarray, *,
              max_step: float = 1e-3, progress: Optional[Progress] = None) -> BatchSolution:
    """Classical RK4 with a fixed step of at most ``max_step``, chosen so that every
    sample of the uniform grid ``t_eval`` is a step point. All members step together.

    A member fails when its state stops being finite.
    """
    wall0, cpu0 = time.perf_counter(), time.process_time()
    Y0 = np.array(Y0, dtype=float)
    N, d = Y0.shape
    t_eval = np.asarray(t_eval, dtype=float)
    T = len(t_eval)
    if T < 2 or not np.allclose(np.diff(t_eval), t_eval[1] - t_eval[0]) or t_eval[0] != t0:
        raise ValueError("rk4_fixed needs a uniform t_eval starting at t0")
    dt_out = t_eval[1] - t_eval[0]
    sub = max(1, int(math.ceil(dt_out / max_step - 1e-9)))
    h = dt_out / sub
    out = np.full((N, T, d), np.nan)
    out[:, 0] = Y0
    y = Y0.copy()
    alive = np.all(np.isfinite(y), axis=1)
    message = ["" if a else "non-finite initial state" for a in alive]
    evals = 0
    stepcount = 0
    with np.errstate(all="ignore"):
        for jo in range(1, T):
            act = np.flatnonzero(alive)
            if act.size == 0:
                break
            ya = y[act]
            for s in range(sub):
                tc = np.full(act.size, t0 + ((jo - 1) * sub + s) * h)
                k1 = fun(tc, ya, act)
                k2 = fun(tc + h / 2, ya + (h / 2) * k1, act)
                k3 = fun(tc + h / 2, ya + (h / 2) * k2, act)
                k4 = fun(tc + h, ya + h * k3, act)
                ya = ya + (h / 6) * (k1 + 2 * k2 + 2 * k3 + k4)
                evals += 4
                stepcount += 1
            good = np.all(np.isfinite(ya), axis=1)
            y[act] = ya
            out[act[good], jo] = ya[good]
            for i in act[~good]:
                alive[i] = False
                message[i] = f"state became non-finite before t = {t_eval[jo]:.6g}"
            if progress is not None:
                progress.update(jo / (T - 1))
    if progress is not None:
        progress.close()
    failed = np.array([bool(m) for m in message])
    steps = np.full(N, stepcount)
    return BatchSolution(t_eval, out, failed, message, steps, np.zeros(N, dtype=int), evals,
                         f"rk4 (fixed step {h:.3g})", None, None,
                         time.perf_counter() - wall0, time.process_time() - cpu0,
                         extra={"h": h})


def _steps_of(method: str, nfev: int) -> int:
    """Accepted + rejected steps of an explicit solve_ivp run, from its evaluations."""
    per = {"RK45": 6, "RK23": 3, "DOP853": 12}.get(method)
    return -1 if per is None else (nfev - 2) // per


def solve_single(fun: Callable, t0: float, t_final: float, y0: np.ndarray, t_eval: np.ndarray, *,
                 member: int = 0, method: str = "DOP853", rtol: float = 1e-9,
                 atol: float = 1e-11, fun1: Optional[Callable] = None) -> BatchSolution:
    """One member with SciPy's explicit Runge–Kutta solver (``method`` of ``solve_ivp``).

    The steps are taken as ``solve_ivp`` takes them (same solver, same tolerances, the
    output grid from each step's dense output), but the loop is ours, so that the
    accepted steps' end points are kept (``extra["steps_t"]``, ``["steps_y"]``) at no
    extra evaluation. ``fun1(t, y)`` is a right-hand side on 1-D arrays; without it the
    batch right-hand side ``fun`` is called on one row. A solver failure is reported,
    with the samples it did not reach set to NaN.
    """
    from scipy.integrate import DOP853, RK23, RK45

    wall0, cpu0 = time.perf_counter(), time.process_time()
    members = np.array([member])
    calls = [0]

    if fun1 is None:
        def f1(tt, yy):
            calls[0] += 1
            return np.asarray(fun(np.array([tt]), yy[None, :], members), dtype=float)[0]
    else:
        def f1(tt, yy):
            calls[0] += 1
            return fun1(tt, yy)

    y0 = np.asarray(y0, dtype=float)
    t_eval = np.asarray(t_eval, dtype=float)
    T = len(t_eval)
    out = np.full((1, T, y0.size), np.nan)
    solver_cls = {"DOP853": DOP853, "RK45": RK45, "RK23": RK23}[method]
    steps_t, steps_y = [t0], [y0.copy()]
    msg = ""
    j = 0
    with np.errstate(all="ignore"):
        solver = solver_cls(f1, t0, y0, t_final, rtol=rtol, atol=atol)
        while solver.status == "running":
            message = solver.step()
            if solver.status == "failed":
                msg = f"solve_ivp ({method}): {message}"
                break
            t_new = solver.t
            steps_t.append(t_new)
            steps_y.append(solver.y.copy())
            j1 = int(np.searchsorted(t_eval, t_new, side="right"))
            if j1 > j:
                out[0, j:j1] = solver.dense_output()(t_eval[j:j1]).T
                j = j1
    failed = bool(msg) or j < T or not np.all(np.isfinite(out))
    if failed and not msg:
        msg = f"solve_ivp ({method}): stopped before t = {t_eval[min(j, T - 1)]:.6g}"
    return BatchSolution(t_eval, out, np.array([failed]), [msg],
                         np.array([-1]), np.array([0]), calls[0],   # steps: see extra
                         f"solve_ivp {method}", rtol, atol,
                         time.perf_counter() - wall0, time.process_time() - cpu0,
                         extra={"nfev": solver.nfev, "nsteps": _steps_of(method, solver.nfev),
                                "steps_t": np.array(steps_t), "steps_y": np.array(steps_y)})
