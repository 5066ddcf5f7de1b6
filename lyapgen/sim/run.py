"""Run a closed loop (one member or a batch) and collect every signal the checks,
the plot and the CSV need."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np
import sympy as sp

from .core import ClosedLoop, Setup
from .integrate import BatchSolution, Progress, dopri45, rk4_fixed, solve_single
from .rate import integrate_rate

# Tolerances. The nominal run is a single solve_ivp (DOP853) at tight tolerances;
# the batch uses the per-member Dormand–Prince integrator, whose accuracy the
# tests and benchmarks/simulate.py check against such a reference run.
SINGLE_RTOL, SINGLE_ATOL = 1e-8, 1e-10
BATCH_RTOL, BATCH_ATOL = 1e-7, 1e-9
FIXED_STEP = 1e-3          # RK4 step for discontinuous laws (upper bound; divides the grid)
SAMPLES_SINGLE = 2001      # output grid of the nominal run
SAMPLES_BATCH = 401


@dataclass
class Run:
    """Signals of N closed-loop trajectories on the common grid ``t``."""

    setup: Setup
    t: np.ndarray          # (T,)
    x: np.ndarray          # (N, T, n)
    xi: np.ndarray         # (N, T, n_xi)
    u: np.ndarray          # (N, T, n_inputs)
    r: np.ndarray          # (T, n_reference)
    V: np.ndarray          # (N, T)
    error: np.ndarray      # (N, T): |tracking or regulation error|
    error_label: str
    theta: np.ndarray      # (N, p)
    x0: np.ndarray         # (N, n)
    solution: BatchSolution
    y: Optional[np.ndarray] = None        # (N, T) tracked output, (N, T, k) for k outputs
    y_ref: Optional[np.ndarray] = None    # (T,) or (T, k) reference of that output
    peak_u_steps: Optional[np.ndarray] = None   # (N, n_inputs) max |u_j| over the steps
    # a rate claim V' ≤ B (Design.rate_check): F = V − ∫_0^t B on the grid (N, T) and its
    # integration tolerance (N,) (lyapgen.sim.rate)
    v_minus_rate: Optional[np.ndarray] = None
    v_minus_rate_tol: Optional[np.ndarray] = None

    @property
    def N(self) -> int:
        return self.x.shape[0]

    @property
    def failed(self) -> np.ndarray:
        return self.solution.failed

    def member(self, i: int) -> "Run":
        """Member ``i`` as a run of its own."""
        sol = self.solution
        sub = BatchSolution(sol.t, sol.y[i:i + 1], sol.failed[i:i + 1], [sol.message[i]],
                            sol.steps[i:i + 1], sol.rejected[i:i + 1], sol.evaluations, sol.method,
                            sol.rtol, sol.atol, sol.wall, sol.cpu)
        return Run(self.setup, self.t, self.x[i:i + 1], self.xi[i:i + 1], self.u[i:i + 1], self.r,
                   self.V[i:i + 1], self.error[i:i + 1], self.error_label, self.theta[i:i + 1],
                   self.x0[i:i + 1], sub, None if self.y is None else self.y[i:i + 1], self.y_ref,
                   None if self.peak_u_steps is None else self.peak_u_steps[i:i + 1],
                   None if self.v_minus_rate is None else self.v_minus_rate[i:i + 1],
                   None if self.v_minus_rate_tol is None else self.v_minus_rate_tol[i:i + 1])


def default_method(setup: Setup, batch: bool) -> str:
    if setup.design.discontinuous:
        return "rk4"
    return "dopri45" if batch else "solve_ivp"


def simulate(setup: Setup, x0: Optional[np.ndarray] = None, theta: Optional[np.ndarray] = None, *,
             xi0: Optional[np.ndarray] = None, method: Optional[str] = None,
             rtol: Optional[float] = None, atol: Optional[float] = None,
             samples: Optional[int] = None, progress: Optional[Progress] = None) -> Run:
    """Simulate the members whose initial states are the rows of ``x0`` (default:
    the simulation block's x0) and true parameters the rows of ``theta``.

    ``method``: "solve_ivp" (one member at a time, DOP853), "dopri45" (the whole
    batch, per-member error control) or "rk4" (fixed step); default: rk4 for a
    discontinuous law, solve_ivp for one member, dopri45 for a batch.
    """
    x0 = np.atleast_2d(setup.x0 if x0 is None else np.asarray(x0, dtype=float))
    N = x0.shape[0]
    theta = np.broadcast_to(np.atleast_2d(setup.theta if theta is None else theta),
                            (N, len(setup.theta))).copy()
    xi0 = np.broadcast_to(setup.xi0 if xi0 is None else np.asarray(xi0, float), (N, setup.n_xi))
    Y0 = np.concatenate([x0, xi0], axis=1)
    method = method or default_method(setup, N > 1)
    T = samples or (SAMPLES_SINGLE if N == 1 else SAMPLES_BATCH)
    tf = setup.t_final
    t_eval = np.linspace(0.0, tf, T)
    loop = ClosedLoop(setup, theta)
    if method == "solve_ivp":
        sols = [solve_single(loop, 0.0, tf, Y0[i], t_eval, member=i, fun1=loop.single(i),
                             rtol=rtol or SINGLE_RTOL, atol=atol or SINGLE_ATOL) for i in range(N)]
        sol = sols[0] if N == 1 else _stack(sols)
    elif method == "dopri45":
        sol = dopri45(loop, 0.0, tf, Y0, t_eval, rtol=rtol or BATCH_RTOL, atol=atol or BATCH_ATOL,
                      progress=progress)
    elif method == "rk4":
        sol = rk4_fixed(loop, 0.0, tf, Y0, t_eval, max_step=FIXED_STEP, progress=progress)
    else:
        raise ValueError(f"unknown integration method {method!r}")
    run = collect(setup, sol, theta, x0)
    if method == "solve_ivp":
        run.peak_u_steps = np.stack([step_peak_u(setup, s) for s in sols])
    return run


def step_peak_u(setup: Setup, sol: BatchSolution) -> np.ndarray:
    """max |u_j| over the accepted steps of a solve_ivp run, (n_inputs,)."""
    ts, ys = sol.extra.get("steps_t"), sol.extra.get("steps_y")
    ni = len(setup.input_names)
    if ts is None or not len(ts) or not ni:
        return np.zeros(ni)
    n = setup.n
    with np.errstate(all="ignore"):
        u = np.asarray(setup.controller.control(ys[:, :n], ys[:, n:], setup.refs(ts)), float)
        return np.nanmax(np.abs(u).reshape(len(ts), ni), axis=0)


def _stack(sols) -> BatchSolution:
    s0 = sols[0]
    return BatchSolution(s0.t, np.concatenate([s.y for s in sols]),
                         np.concatenate([s.failed for s in sols]),
                         sum((s.message for s in sols), []),
                         np.concatenate([s.steps for s in sols]),
                         np.concatenate([s.rejected for s in sols]),
                         sum(s.evaluations for s in sols), s0.method, s0.rtol, s0.atol,
                         sum(s.wall for s in sols), sum(s.cpu for s in sols))


def collect(setup: Setup, sol: BatchSolution, theta: np.ndarray, x0: np.ndarray) -> Run:
    """Evaluate u, V, r and the error along the sampled trajectories."""
    n, n_xi = setup.n, setup.n_xi
    N, T, _ = sol.y.shape
    x = sol.y[:, :, :n]
    xi = sol.y[:, :, n:]
    t = sol.t
    r = setup.refs(t)                                   # (T, nr)
    rb = np.broadcast_to(r, (N,) + r.shape)
    ctl = setup.controller
    with np.errstate(all="ignore"):
        u = np.asarray(ctl.control(x.reshape(N * T, n), xi.reshape(N * T, n_xi),
                                   rb.reshape(N * T, r.shape[1])), dtype=float).reshape(N, T, -1)
        thb = np.broadcast_to(theta[:, None, :], (N, T, theta.shape[1]))
        V = np.asarray(ctl.lyapunov(x, xi, rb, thb), dtype=float).reshape(N, T)
        err, label, y, yref = error_signal(setup, x, xi, rb, t)
        rate = integrate_rate(setup, t, x, xi, r, theta)
    run = Run(setup, t, x, xi, u, r, V, err, label, theta, x0, sol, y, yref)
    if rate is not None:
        run.v_minus_rate, run.v_minus_rate_tol = rate
    return run


def error_signal(setup: Setup, x, xi, r, t):
    """(|error|, label, tracked output or None, its reference or None).

    Tracking with an ``output``: y − y_r. A mechanical plant with a reference:
    |q − q_d|. Otherwise the design's own error ``Design.error`` if it has
    one (e.g. MRAC's x − x_m), else the regulation error |x|.
    """
    d = setup.design
    plant = d.plant
    sig = setup.refs.signal_values(t)                   # (T, k)
    outputs = plant.outputs or ((plant.output,) if plant.output is not None else ())
    # MRAC's references are commands of the reference model: its error is e = x − x_m
    tracks = d.reference and d.method != "mrac"
    if len(outputs) > 1 and tracks:
        names = [s.name for s in d.states]
        idx = [names.index(o.name) for o in outputs]
        y = x[..., idx]                                 # (N, T, k)
        yr = sig[:, :len(idx)]                          # (T, k)
        label = f"tracking error |y − y_r| (y = {', '.join(o.name for o in outputs)})"
        return np.sqrt(((y - yr) ** 2).sum(-1)), label, y, yr
    if plant.output is not None and tracks:
        i = [s.name for s in d.states].index(plant.output.name)
        y = x[..., i]
        yr = sig[:, 0]
        return np.abs(y - yr), f"tracking error |{plant.output.name} − y_r|", y, yr
    if plant.kind == "mechanical" and d.reference and sig.shape[1]:
        k = sig.shape[1]
        q = x[..., :k]
        return np.sqrt(((q - sig) ** 2).sum(-1)), "tracking error |q − q_d|", None, None
    e = d.error
    if e:
        fn = _quantity(setup, e)
        vals = fn(x, xi, r)
        return np.sqrt((vals ** 2).sum(-1)), "error |e|", None, None
    return np.sqrt((x ** 2).sum(-1)), "regulation error |x|", None, None


def _quantity(setup: Setup, exprs):
    d = setup.design
    exprs = list(exprs) if isinstance(exprs, (tuple, list)) else [exprs]
    from .core import _inline
    exprs = [e.xreplace(d.gain_defaults) for e in _inline(d, exprs)]
    args = list(d.states) + list(d.controller_states) + list(d.reference)
    fn = sp.lambdify(args, exprs, modules="numpy")

    def call(x, xi, r):
        cols = [x[..., i] for i in range(x.shape[-1])] + [xi[..., i] for i in range(xi.shape[-1])] \
            + [r[..., i] for i in range(r.shape[-1])]
        vals = fn(*cols)
        return np.stack([np.broadcast_to(v, x.shape[:-1]) for v in vals], axis=-1)
    return call
