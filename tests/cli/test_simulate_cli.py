"""`lyapgen simulate` / `lyapgen verify` end to end: checks, figure, CSV, batch, exit status."""
import csv
from pathlib import Path

import numpy as np

from lyapgen.cli import main

ROOT = Path(__file__).resolve().parents[2]
LQR = ROOT / "examples" / "lqr_double_integrator.yaml"
ADAPTIVE = ROOT / "examples" / "adaptive2.yaml"


def test_simulate_writes_a_png_with_the_expected_panels(tmp_path, capsys, example_design):
    png = tmp_path / "out.png"
    assert main(["simulate", str(ADAPTIVE), "--plot", str(png)]) == 0
    out = capsys.readouterr().out
    assert "[pass] V non-increasing" in out and str(png) in out
    import matplotlib.image as mpimg
    img = mpimg.imread(png)
    assert img.ndim == 3 and img.shape[0] > 400 and img.shape[1] > 400
    assert img[..., :3].std() > 0.05                    # not a blank canvas
    # the figure behind it: one panel per signal group, labelled
    from lyapgen.sim import make_setup, simulate
    from lyapgen.sim.output import figure
    run = simulate(make_setup(example_design("adaptive2")))
    fig = figure(run)
    labels = [ax.get_ylabel() for ax in fig.axes]
    assert labels == ["error", "states x", "control u", "controller states ξ", "V"]
    assert fig.axes[-1].get_xlabel() == "time t [s]"
    assert all(ax.get_legend() is not None for ax in fig.axes)


def test_tracking_plot_shows_output_against_reference_and_true_parameters(tmp_path, example_design):
    from lyapgen.sim import make_setup, simulate
    from lyapgen.sim.output import figure
    d = example_design("mrac_nonlinear")
    fig = figure(simulate(make_setup(d)))
    assert fig.axes[0].get_title() == "error |e|"           # MRAC: x - x_m
    assert fig.axes[3].get_title() == "estimates vs true values"
    legend = [t.get_text() for t in fig.axes[3].get_legend().get_texts()]
    assert "true theta1" in legend and "theta1_hat" in legend
    d = example_design("backstepping3")
    fig = figure(simulate(make_setup(d)))
    assert fig.axes[0].get_title() == "output vs reference"
    assert [t.get_text() for t in fig.axes[0].get_legend().get_texts()][1] == "y_r (reference)"
    assert fig.axes[1].get_ylabel() == "tracking error"
    assert fig.axes[1].get_title().startswith("tracking error")
    # overparameterised estimates (a_hat1, a_hat2 of a) get the true value of their parameter
    run = simulate(make_setup(example_design("adaptive2")))
    fig = figure(run)
    ax = next(a for a in fig.axes if a.get_ylabel() == "controller states ξ")
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "a_hat1" in legend and "true a" in legend and "true b" in legend
    assert ax.get_title() == "estimates vs true values"


def test_csv_has_one_column_per_signal_and_a_header(tmp_path):
    out = tmp_path / "run.csv"
    assert main(["simulate", str(ADAPTIVE), "--csv", str(out)]) == 0
    with out.open() as fh:
        rows = list(csv.reader(fh))
    header, body = rows[0], np.array(rows[1:], dtype=float)
    # t, states, controller states, inputs, references (none: regulation), V
    assert header == ["t", "x1", "x2", "a_hat1", "b_hat1", "a_hat2", "b_hat2", "u", "V"]
    assert body.shape == (2001, len(header))
    assert body[0, 0] == 0.0 and body[-1, 0] == 15.0 and np.all(np.diff(body[:, 0]) > 0)
    assert np.allclose(body[0, 1:3], [1.0, 0.0])       # x0 of the plant file


def test_a_failing_check_exits_1_and_is_named(tmp_path, capsys):
    """A performance figure decides only where simulation.checks sets its limit (docs/cli.md §5)."""
    short = tmp_path / "lqr_short.yaml"
    short.write_text(LQR.read_text().replace("t_final: 10", "t_final: 0.5"))
    assert "t_final: 0.5" in short.read_text()
    assert main(["simulate", str(short)]) == 0          # not settled, but no spec says it must
    cap = capsys.readouterr()
    assert "[info] final error" in cap.out and "[info] settling time: never settled" in cap.out
    spec = short.read_text().replace("t_final: 0.5", "t_final: 0.5\n  checks: {final_error: 0.01}")
    short.write_text(spec)
    assert main(["simulate", str(short)]) == 1
    cap = capsys.readouterr()
    assert "[FAIL] final error" in cap.out and "failed: final error" in cap.out
    assert "limit 0.01 (simulation.checks.final_error)" in cap.out
    assert "simulation check failed" in cap.err


def test_batch_prints_a_summary_of_the_worst_members(capsys):
    assert main(["simulate", str(LQR), "--batch", "8", "--seed", "2"]) == 0
    out = capsys.readouterr().out
    assert "batch of 8 initial conditions around x0 (seed 2)" in out
    assert "[pass] V non-increasing: 8/8 members pass" in out
    assert "worst 5 members" in out


def test_verify_runs_the_simulation_checks(capsys):
    assert main(["verify", str(LQR)]) == 0
    out = capsys.readouterr().out
    assert "[pass] V non-increasing" in out and "[info] final error" in out
    assert main(["verify", str(LQR), "--no-simulate"]) == 0
    assert "V non-increasing" not in capsys.readouterr().out
