"""``lyapgen report``: the derivation of a design, readable, as HTML, Markdown or LaTeX.

The report runs the design, its proof, the code generator (in memory: nothing is written to
``generated/``) and, when the plant file has a ``simulation`` block, the closed-loop
simulation with the generated NumPy controller, and writes what a textbook would print: the
plant, why it fits the method, every step's named quantities (z_i, α_i, τ_i, the partial
derivatives ∂α_{i−1}/∂x_k), the laws, V and the proven V', each check, the gains, the emitted
files and the figure. See docs/cli.md.

The output is deterministic: no timestamps, no absolute paths, figure metadata off; the
checks' wall-clock times appear only with ``timings=True``.
"""
from __future__ import annotations

import io
import os
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import PlantError, Problem

FORMATS = {".html": "html", ".md": "markdown", ".tex": "latex"}


def default_path(plant_name: str) -> Path:
    return Path(f"{plant_name}-report.html")


def check_output(path) -> str:
    """The format of an output path, or a PlantError (exit 2) if the path cannot be used.

    Checked before any work: the suffix must be .html, .md or .tex, the directory must
    exist and be writable, and the path must not be a directory.
    """
    path = Path(path)
    fmt = FORMATS.get(path.suffix.lower())
    if fmt is None:
        raise PlantError(Problem(str(path), "", None, f"unknown report suffix "
                                 f"{path.suffix or '(none)'!r}; use .html, .md or .tex"))
    parent = path.parent if str(path.parent) else Path(".")
    if path.is_dir():
        raise PlantError(Problem(str(path), "", None, "the report output is a directory"))
    if not parent.is_dir():
        raise PlantError(Problem(str(path), "", None, f"cannot write the report: directory "
                                 f"{parent} does not exist"))
    if not os.access(parent, os.W_OK) or (path.exists() and not os.access(path, os.W_OK)):
        raise PlantError(Problem(str(path), "", None, "cannot write the report: not writable"))
    return fmt


@dataclass
class Report:
    """A rendered report: its text, the figure files it references, whether the claim held."""

    text: str
    format: str
    figures: dict = field(default_factory=dict)     # file name -> PNG bytes (md, tex)
    passed: bool = True


def figure_png(run) -> bytes:
    """The simulation figure as PNG bytes, without the metadata that would vary."""
    import matplotlib.pyplot as plt

    from ..sim.output import figure
    fig = figure(run)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=80, metadata={"Software": None})
    plt.close(fig)
    return buf.getvalue()


def simulation_result(design) -> tuple:
    """Simulate ``design`` with its generated NumPy controller: ``(run, checks, png)``."""
    from ..sim import checks, make_setup, simulate
    run = simulate(make_setup(design, "numpy"))
    return run, checks(run), figure_png(run)


def make_report(design, fmt: str = "html", *, simulate: bool = True, timings: bool = False,
                figure_name: str | None = None, points: int = 4, simulation=None) -> Report:
    """Derive, prove, render (in memory) and simulate ``design``; return the report.

    ``fmt`` is ``html``, ``markdown`` or ``latex``. The figure is embedded in HTML and
    referenced as ``figure_name`` (default ``<name>-sim.png``) by the other formats.
    ``simulation`` reuses a ``(run, checks, png)`` triple of :func:`simulation_result`.
    """
    from ..codegen import render
    from ..verify import verify
    from .content import build
    from .formats import to_html, to_latex, to_markdown

    proof = verify(design, points=points)
    emitted = render(design, "all")
    sim = simulation
    if sim is None and simulate and design.plant.simulation is not None:
        sim = simulation_result(design)
    doc = build(design, proof, simulation=sim, emitted=emitted, timings=timings)
    figures = {}
    if sim is not None:
        from .document import Figure
        name = figure_name or f"{design.plant.name}-sim.png"
        for i, b in enumerate(doc.blocks):
            if isinstance(b, Figure):
                doc.blocks[i] = Figure(b.png, b.caption, name)
                if fmt != "html":
                    figures[name] = b.png
    writer = {"html": to_html, "markdown": to_markdown, "latex": to_latex}[fmt]
    sim_ok = sim is None or all(c.passed for c in sim[1])
    return Report(writer(doc), fmt, figures, proof.passed and sim_ok)


def write_report(design, path=None, *, simulate: bool = True, timings: bool = False) -> tuple:
    """Write the report of ``design`` to ``path`` (default ``<name>-report.html``).

    Returns ``(Report, [paths written])``. A figure referenced by Markdown or LaTeX is
    written beside the report as ``<report stem>-sim.png``.
    """
    path = Path(path) if path is not None else default_path(design.plant.name)
    fmt = check_output(path)
    rep = make_report(design, fmt, simulate=simulate, timings=timings,
                      figure_name=f"{path.stem}-sim.png")
    written = []
    _write_if_changed(path, rep.text.encode("utf-8"))
    written.append(path)
    for name, data in rep.figures.items():
        fpath = path.parent / name
        _write_if_changed(fpath, data)
        written.append(fpath)
    return rep, written


def _write_if_changed(path: Path, data: bytes) -> None:
    try:
        if path.read_bytes() == data:
            return
    except OSError:
        pass
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)
