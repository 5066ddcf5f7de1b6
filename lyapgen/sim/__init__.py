"""Closed-loop simulation of the true plant with a *generated* controller.

``lyapgen verify`` calls :func:`run_checks` when the plant file has a
``simulation`` block; ``lyapgen simulate`` calls :func:`simulate_command`.

Layers: :mod:`.core` (true plant, references, loading the generated controller,
the closed-loop right-hand side), :mod:`.integrate` (batch integrators),
:mod:`.run` (one run → every signal), :mod:`.checks`, :mod:`.batch`,
:mod:`.output` (plot, CSV), :mod:`.compiled` (the whole closed loop in C, used by
``--batch``), :mod:`.sweep` (``lyapgen sweep`` on Dask).
"""
from __future__ import annotations

import sys

from .checks import SimCheck, checks, metrics  # noqa: F401
from .core import Controller, Setup, generate_controller, make_setup  # noqa: F401
from .run import Run, simulate  # noqa: F401

__all__ = ["run_checks", "simulate_command", "simulate", "make_setup", "generate_controller",
           "checks", "metrics", "SimCheck", "Controller", "Setup", "Run"]


def _print_checks(run, stream, title) -> bool:
    print(title, file=stream)
    ok = True
    for c in checks(run):
        print("  " + c.line(), file=stream)
        ok = ok and c.passed
    failed = [c.name for c in checks(run) if not c.passed]
    if failed:
        print("  failed: " + ", ".join(failed), file=stream)
    return ok


def _title(setup, run) -> str:
    d = setup.design
    return (f"simulate {d.plant.name} ({d.method}) with the {setup.controller.name}, "
            f"t = 0..{setup.t_final:g}, {run.solution.method}")


def run_checks(design, stream=None, controller: str = "numpy") -> bool:
    """Run the nominal simulation, print each check with its figure, return overall pass."""
    stream = stream if stream is not None else sys.stdout
    setup = make_setup(design, controller)
    run = simulate(setup)
    return _print_checks(run, stream, _title(setup, run))


def simulate_command(design, *, plot=None, csv=None, batch: int = 0, seed: int = 0,
                     controller: str = "numpy", stream=None, vary_parameters: float = 0.0) -> bool:
    """``lyapgen simulate``: the nominal run with its checks, the figure and the CSV,
    then an optional batch of ``batch`` random initial conditions with a summary
    of the worst members. Returns False when any check fails."""
    from .batch import run_batch, summary
    from .output import plot as write_plot
    from .output import write_csv

    stream = stream if stream is not None else sys.stdout
    setup = make_setup(design, controller)
    run = simulate(setup)
    ok = _print_checks(run, stream, _title(setup, run))
    if plot:
        print(f"  figure: {write_plot(run, plot)}", file=stream)
    if csv:
        print(f"  trajectory: {write_csv(run, csv)} ({run.t.size} rows)", file=stream)
    if batch:
        brun = run_batch(setup, batch, seed, vary_parameters)
        bok, lines = summary(brun)
        print(f"batch of {batch} initial conditions around x0 (seed {seed}):", file=stream)
        for line in lines:
            print(line, file=stream)
        ok = ok and bok
    return ok
