"""The figure (``--plot``) and the trajectory table (``--csv``) of one run."""
from __future__ import annotations

import csv as _csv
from pathlib import Path

import numpy as np

from .run import Run


def csv_columns(run: Run) -> list:
    """Header of the CSV: t, states, controller states, inputs, references, V."""
    s = run.setup
    return (["t"] + list(s.state_names) + list(s.xi_names) + list(s.input_names)
            + list(s.reference_names) + ["V"])


def write_csv(run: Run, path, member: int = 0) -> Path:
    path = Path(path)
    cols = [run.t[:, None], run.x[member], run.xi[member], run.u[member], run.r,
            run.V[member][:, None]]
    table = np.concatenate(cols, axis=1)
    with path.open("w", newline="") as fh:
        w = _csv.writer(fh)
        w.writerow(csv_columns(run))
        for row in table:
            w.writerow([repr(float(v)) for v in row])
    return path


def estimate_pairs(run: Run) -> list:
    """(controller-state index, true value or None) for each controller state:
    ``<p>_hat`` estimates parameter ``p``, and so does ``<p>_hat<i>`` (the estimate of p
    in step i of an overparameterised design); its true value is drawn beside it.
    Lumped estimates (robots) and reference-model states have no 1:1 true value."""
    import re
    s = run.setup
    out = []
    for j, name in enumerate(s.xi_names):
        true = None
        m = re.fullmatch(r"(.+)_hat\d*", name)
        stem = m.group(1) if m else None
        if stem in s.parameter_names:
            true = float(run.theta[0, s.parameter_names.index(stem)])
        out.append((j, true))
    return out


def plot(run: Run, path, member: int = 0) -> Path:
    """Write :func:`figure` as a PNG (Agg backend)."""
    import matplotlib.pyplot as plt

    fig = figure(run, member)
    path = Path(path)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def figure(run: Run, member: int = 0):
    """One figure, stacked panels sharing the time axis: output against reference
    (or the regulation error), for tracking designs the tracking error, states, control,
    controller states (estimates with their true values, dashed), V(t)."""
    import matplotlib
    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    s = run.setup
    t = run.t
    tracking = run.y is not None or (s.design.plant.kind == "mechanical" and s.design.reference)
    panels = ["output"] + (["tracking error"] if tracking else []) + ["states", "control"]
    if s.n_xi:
        panels.append("xi")
    panels.append("V")
    fig, axes = plt.subplots(len(panels), 1, sharex=True, figsize=(8, 2.2 * len(panels) + 0.6))
    axes = np.atleast_1d(axes)
    title = f"{s.design.plant.name} ({s.design.method}), {s.controller.name}"
    fig.suptitle(title)
    for ax, what in zip(axes, panels):
        if what == "output":
            if run.y is not None and run.y.ndim == 3:          # several outputs
                for k, o in enumerate(s.design.plant.outputs):
                    line, = ax.plot(t, run.y[member, :, k], label=o.name)
                    ax.plot(t, run.y_ref[:, k], "--", color=line.get_color(),
                            label=f"{o.name} reference")
                ax.set_ylabel("outputs")
                ax.set_title("outputs vs references", fontsize=9)
            elif run.y is not None:
                name = s.design.plant.output.name
                ax.plot(t, run.y[member], label=name)
                ax.plot(t, run.y_ref, "--", label="y_r (reference)")
                ax.set_ylabel("output")
                ax.set_title("output vs reference", fontsize=9)
            elif s.design.plant.kind == "mechanical" and s.design.reference:
                sig = s.refs.signal_values(t)
                for k in range(sig.shape[1]):
                    line, = ax.plot(t, run.x[member, :, k], label=s.state_names[k])
                    ax.plot(t, sig[:, k], "--", color=line.get_color(),
                            label=f"{s.state_names[k]}_d")
                ax.set_ylabel("coordinates")
                ax.set_title("coordinates vs reference", fontsize=9)
            else:
                ax.plot(t, run.error[member], label=run.error_label)
                ax.set_ylabel("error")
                ax.set_title(run.error_label, fontsize=9)
        elif what == "tracking error":
            e = run.error[member]
            if np.all(e[np.isfinite(e)] > 0):
                ax.semilogy(t, e, label=run.error_label)
            else:
                ax.plot(t, e, label=run.error_label)
            ax.set_ylabel("tracking error")
            ax.set_title(run.error_label, fontsize=9)
        elif what == "states":
            for i, name in enumerate(s.state_names):
                ax.plot(t, run.x[member, :, i], label=name)
            ax.set_ylabel("states x")
            ax.set_title("states", fontsize=9)
        elif what == "control":
            for i, name in enumerate(s.input_names):
                ax.plot(t, run.u[member, :, i], label=name)
            ax.set_ylabel("control u")
            ax.set_title("control", fontsize=9)
            peak = np.nanmax(np.abs(run.u[member])) if run.u.shape[-1] else 0
            tail = np.nanmax(np.abs(run.u[member, t.size // 10:])) if run.u.shape[-1] else 0
            if tail > 0 and peak > 50 * tail:     # an initial spike would hide the rest
                ax.set_yscale("symlog", linthresh=max(tail, 1e-6))
        elif what == "xi":
            pairs = estimate_pairs(run)
            any_true = False
            for j, true in pairs:
                line, = ax.plot(t, run.xi[member, :, j], label=s.xi_names[j])
                if true is not None:
                    any_true = True
                    stem = s.xi_names[j].rsplit("_hat", 1)[0]
                    ax.axhline(true, ls="--", color=line.get_color(), label=f"true {stem}")
            ax.set_ylabel("controller states ξ")
            title = "estimates vs true values" if any_true else "controller states"
            ax.set_title(title, fontsize=9)
        elif what == "V":
            v = run.V[member]
            if np.all(v[np.isfinite(v)] > 0):
                ax.semilogy(t, v, label="V")
            else:
                ax.plot(t, v, label="V")
            if s.ultimate_bound is not None:
                ax.axhline(s.ultimate_bound, ls=":", color="k", label="ultimate bound")
            ax.set_ylabel("V")
            ax.set_title("Lyapunov function V(t)", fontsize=9)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=7, ncol=min(4, max(1, len(ax.get_lines()))))
    axes[-1].set_xlabel("time t [s]")
    fig.tight_layout()
    return fig
