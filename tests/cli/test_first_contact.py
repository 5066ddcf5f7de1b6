"""A newcomer's mistakes end in exit 2 with file, line and key, checked before long work;
performance figures decide only where simulation.checks sets them; the disturbance is
simulated for every method; the summary is readable."""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

import lyapgen.plant as plant_pkg
from lyapgen.cli import main
from lyapgen.errors import InternalError, LyapgenError, OutputError

ROOT = Path(__file__).resolve().parents[2]
EX = ROOT / "examples"
CHAIN3 = (EX / "chain3.yaml").read_text()


@pytest.fixture
def nothing_runs(monkeypatch):
    """Fail loudly if the command gets as far as loading the plant."""
    def boom(*a, **k):
        raise AssertionError("the plant was loaded: the output check came too late")
    monkeypatch.setattr(plant_pkg, "load_plant", boom)


@pytest.mark.parametrize("args, fragment", [
    (["simulate", "{ex}", "--plot", "{tmp}/nodir/x.png"],
     "--plot {tmp}/nodir/x.png: the directory"),
    (["simulate", "{ex}", "--plot", "{tmp}/out.jpgx"], "unknown figure format ('.jpgx')"),
    (["simulate", "{ex}", "--csv", "/nonexist/x.csv"],
     "--csv /nonexist/x.csv: the directory /nonexist"),
    (["simulate", "{ex}", "--csv", "{tmp}"], "is a directory"),
    (["design", "{ex}", "-o", "/proc/x"], "-o /proc/x: cannot write in /proc"),
    (["design", "{ex}", "-o", "{ex}"], "exists and is not a directory"),
])
def test_output_paths_checked_first(args, fragment, tmp_path, capsys, nothing_runs):
    fill = {"ex": str(EX / "chain3.yaml"), "tmp": str(tmp_path)}
    before = sorted(tmp_path.rglob("*"))
    assert main([a.format(**fill) for a in args]) == 2
    err = capsys.readouterr().err
    assert fragment.format(**fill) in err and "internal error" not in err
    assert sorted(tmp_path.rglob("*")) == before


def test_output_probe_leaves_the_directory_untouched(tmp_path):
    from lyapgen.outputs import check_directory
    st = tmp_path.stat()
    check_directory(tmp_path, "-o")
    assert list(tmp_path.iterdir()) == [] and tmp_path.stat().st_mtime_ns == st.st_mtime_ns


def test_generate_into_an_unwritable_place_is_an_output_error(tmp_path):
    from lyapgen.codegen import generate
    from lyapgen.design import design
    from lyapgen.plant import load_plant
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(OutputError):
        generate(design(load_plant(EX / "lqr_double_integrator.yaml")), blocker / "sub")


@pytest.mark.parametrize("ref, culprit", [("Abs(sin(t))", "sign"), ("Min(t, 1)", "Heaviside"),
                                          ("sign(sin(t))", "DiracDelta")])
@pytest.mark.parametrize("command", ["design", "simulate", "verify"])
def test_reference_not_smooth_enough_is_refused(ref, culprit, command, tmp_path, capsys):
    plant = tmp_path / "chain3.yaml"
    plant.write_text(CHAIN3.replace("reference: sin(t)", f"reference: {ref}"))
    line = next(i for i, t in enumerate(plant.read_text().splitlines(), 1) if "reference:" in t)
    out = tmp_path / "out"
    args = [command, str(plant)] + (["-o", str(out)] if command == "design" else [])
    assert main(args) == 2
    err = capsys.readouterr().err
    assert f"chain3.yaml:{line}: simulation.reference (line {line})" in err
    assert "not smooth enough" in err and "its first 3 derivatives" in err and culprit in err
    assert not out.exists()


def test_smooth_reference_and_a_regulator_pass_the_check():
    from lyapgen.design import design
    from lyapgen.plant import plant_from_text
    from lyapgen.sim.core import check_reference
    check_reference(design(plant_from_text(CHAIN3.replace("sin(t)", "tanh(t - 2) + exp(-t)"))))
    # MRAC reads only r itself: a piecewise reference is fine there
    mrac = (EX / "mrac_second_order.yaml").read_text()
    assert "reference:" in mrac
    text = re.sub(r"reference: .*", "reference: sign(sin(0.5*t))", mrac)
    check_reference(design(plant_from_text(text)))


def test_internal_failures_are_not_input_errors():
    assert not issubclass(InternalError, LyapgenError)
    for path in (ROOT / "lyapgen").rglob("*.py"):
        text = path.read_text()
        assert not re.search(r"Error\(\s*f?[\"']internal error", text), path
        assert not re.search(r"_err\([^)]*f?[\"']internal error", text), path


# -- simulation: specs and disturbances -------------------------------------------------

SCALAR = """name: dist1
states: [x1]
inputs: [u]
parameters:
  theta: {unknown: true}
dynamics:
  x1: theta*x1 + u
design:
  method: tuning_functions
simulation:
  parameters: {theta: 1.0}
  x0: [1.0]
  t_final: 10
"""


def _run(text):
    from lyapgen.design import design
    from lyapgen.plant import plant_from_text
    from lyapgen.sim import checks, make_setup, simulate
    run = simulate(make_setup(design(plant_from_text(text))))
    return run, {c.name: c for c in checks(run)}


@pytest.mark.parametrize("dist", ["0.5", "{x1: 0.5}"])
def test_disturbance_applied_for_every_method_and_claim_not_reported(dist):
    run0, c0 = _run(SCALAR)
    assert abs(run0.x[0, -1, 0]) < 1e-3 and not c0["V non-increasing"].info
    run, c = _run(SCALAR + f"  disturbance: {dist}\n")
    # δ = 0.5 on x1' = θx1 + u + δ: the adaptive loop leaves an error
    assert abs(run.x[0, -1, 0]) > 0.05
    v = c["V non-increasing"]
    assert v.info and v.passed and "assumes no disturbance" in v.figure
    assert v.line().startswith("[info]")


def test_matched_disturbance_enters_every_input_channel():
    from lyapgen.design import design
    from lyapgen.plant import plant_from_text
    from lyapgen.sim.core import disturbed_rhs
    d = design(plant_from_text(SCALAR + "  disturbance: 0.25*sin(t)\n"))
    rhs = disturbed_rhs(d, list(d.plant_rhs))
    x1, u = d.states[0], d.inputs[0]
    import sympy as sp
    assert sp.simplify(rhs[0] - (d.plant_rhs[0] + sp.Rational(1, 4) * sp.sin(d.plant.t))) == 0
    assert rhs[0].has(u) and rhs[0].has(x1)


def test_performance_figures_decide_only_with_simulation_checks():
    short = SCALAR.replace("t_final: 10", "t_final: 1")
    _, c = _run(short)
    for name in ("final error", "settling time", "peak control effort"):
        assert c[name].info and c[name].passed, c[name].line()
    _, c = _run(short + "  checks: {settle_by: 0.5, final_error: 1e-6, max_control: 0.1, "
                        "settle_band: 0.5}\n")
    for name in ("final error", "peak control effort"):
        assert not c[name].info and not c[name].passed, c[name].line()
    assert "simulation.checks.max_control" in c["peak control effort"].figure
    assert "|e| ≤ 0.5" in c["settling time"].figure


def test_bad_checks_key_is_refused():
    from lyapgen.plant import plant_from_text
    with pytest.raises(LyapgenError, match="settle_bye"):
        plant_from_text(SCALAR + "  checks: {settle_bye: 3}\n")
    with pytest.raises(LyapgenError, match="must be positive"):
        plant_from_text(SCALAR + "  checks: {final_error: -1}\n")


def test_peak_control_includes_the_integrators_steps():
    run, c = _run(SCALAR)
    grid = np.nanmax(np.abs(run.u[0]))
    assert run.peak_u_steps is not None and run.peak_u_steps.shape == (1, 1)
    assert f"{max(grid, run.peak_u_steps[0, 0]):.4g}" in c["peak control effort"].figure


# -- readable output ------------------------------------------------------------------

LQR2 = """name: lqr_full
states: [x1, x2, x3]
inputs: [u1, u2]
dynamics:
  x1: x2 + 0.3*x3
  x2: -0.7*x1 + u1 + 0.5*u2
  x3: 0.4*x1 - x3 + 0.8*u1 + u2
design:
  method: lqr
  Q: [[2.3, 0.4, -0.3], [0.4, 1.7, 0.2], [-0.3, 0.2, 3.1]]
  R: [[1.3, 0.37], [0.37, 0.9]]
"""


def test_summary_prints_numbers_readably(tmp_path, capsys):
    plant = tmp_path / "lqr_full.yaml"
    plant.write_text(LQR2)
    assert main(["design", str(plant), "-o", str(tmp_path / "out")]) == 0
    out = capsys.readouterr().out
    vline = next(line for line in out.splitlines() if line.startswith("  V' ="))
    assert not re.search(r"\d{10}", vline), vline
    assert "K = [" in out and "P = [" in out
    sontag = tmp_path / "sontag.yaml"
    sontag.write_text((EX / "sontag_cubic.yaml").read_text())
    assert main(["design", str(sontag), "-o", str(tmp_path / "out")]) == 0
    vline = next(line for line in capsys.readouterr().out.splitlines() if line.startswith("  V' ="))
    assert "Piecewise" not in vline and "where" in vline and "otherwise" in vline


def test_check_mode_does_not_claim_it_wrote(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["design", str(EX / "lqr_double_integrator.yaml"), "-o", str(out)]) == 0
    assert "(written)" in capsys.readouterr().out
    (out / "lqr_double_integrator.py").write_text("# edited\n")
    assert main(["design", str(EX / "lqr_double_integrator.yaml"), "-o", str(out), "--check"]) == 1
    text = capsys.readouterr().out
    assert "(changed)" not in text and "(written)" not in text
    assert "lqr_double_integrator.py" in text and "would be rewritten" in text
    assert "up to date" in text
    assert (out / "lqr_double_integrator.py").read_text() == "# edited\n"


def test_wrong_state_order_suggests_the_chain_order():
    from lyapgen.design import design
    from lyapgen.plant import plant_from_text
    text = """name: two
states: [x2, x1]
inputs: [u]
dynamics:
  x1: x2 + x1**2
  x2: u
design:
  method: backstepping
"""
    with pytest.raises(LyapgenError) as exc:
        design(plant_from_text(text))
    assert "the states in the order [x1, x2] would be" in str(exc.value)


def test_reference_of_one_output_not_smooth_names_that_output(tmp_path, capsys):
    text = (EX / "triangular2.yaml").read_text().replace("x3: 0.5}", "x3: Abs(t - 1)}")
    assert "Abs(t - 1)" in text
    plant = tmp_path / "triangular2.yaml"
    plant.write_text(text)
    assert main(["verify", str(plant), "--no-simulate"]) == 2
    err = capsys.readouterr().err
    assert "simulation.reference.x3" in err and "not smooth enough" in err
