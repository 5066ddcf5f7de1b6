"""``lyapgen sweep``: argument checking (exit 2 before any work), reproducibility across
worker counts, a broken controller in the report, the command on a 2-worker LocalCluster."""
import csv
import functools
import re
from pathlib import Path

import numpy as np
import pytest

from lyapgen.cli import main
from lyapgen.design import design
from lyapgen.plant import load_plant
from lyapgen.sim import sweep as SW

ROOT = Path(__file__).resolve().parents[2]
CHAIN3 = ROOT / "examples" / "chain3.yaml"
LQR = ROOT / "examples" / "lqr_double_integrator.yaml"


@functools.cache
def _design(path):
    return design(load_plant(str(path)))


@pytest.mark.parametrize("extra, message", [
    (["--x0-box", "0:1,2"], "one LO:HI"),
    (["--x0-box", "0:1,a:2,0"], "is not a number"),
    (["--x0-box", "1:0,0,0"], "LO > HI"),
    (["--x0-box", "0:1:2,0,0"], "is not LO:HI"),
    (["--param-box", "nope=0:1"], "'nope' is not an unknown parameter"),
    (["--param-box", "theta"], "expected P=LO:HI"),
    (["--param-box", "theta=0:inf"], "not a finite number"),
    (["--out", "table.txt"], "must end in .csv or .parquet"),
    (["--out", "no/such/dir/t.csv"], "does not exist"),
    (["--plot", "fig.jpg"], "must end in .png"),
    (["--scheduler", "dask-local:0"], "at least 1"),
    (["--scheduler", "yarn"], "expected local, dask-local:W"),
    (["--n", "0"], "at least one member"),
])
def test_bad_arguments_exit_2_before_any_work(tmp_path, monkeypatch, capsys, extra, message):
    monkeypatch.chdir(tmp_path)
    assert main(["sweep", str(CHAIN3), *extra]) == 2
    err = capsys.readouterr().err
    assert message in err
    assert list(tmp_path.iterdir()) == []


def test_draws_are_reproducible_and_in_the_box():
    from lyapgen.sim import make_setup
    s = make_setup(_design(CHAIN3), "numpy")
    box = SW.boxes(s, "-1:1,0,0.5:0.75", "theta=0.2:0.4")
    a, b = SW.draw(box, 500, 7), SW.draw(box, 500, 7)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    x0, th = a
    assert x0[:, 0].min() >= -1 and x0[:, 0].max() <= 1 and np.all(x0[:, 1] == 0)
    assert np.all((x0[:, 2] >= 0.5) & (x0[:, 2] <= 0.75))
    assert np.all((th >= 0.2) & (th <= 0.4))
    # defaults: x0 +- max(0.5, 50 % |x0|); no bounds in the file: simulation value +- 50 %
    (_, xlo, xhi), (_, plo, phi) = SW.boxes(s, None, None)
    assert np.allclose(xlo, [0.0, -0.5, -0.5]) and np.allclose(xhi, [1.0, 0.5, 0.5])
    assert np.allclose(plo, [0.35]) and np.allclose(phi, [1.05])


def _flip_first_output(text: str) -> str:
    """Negate the first control output of the generated C: the row function the scalar
    and batch entry points share writes it through ``lg_o0``."""
    out, k = re.subn(r"(?m)^    \*lg_o0 = (.*);$", r"    *lg_o0 = -(\1);", text, count=1)
    assert k == 1, "generated C layout changed"
    return out


def test_a_broken_controller_shows_failing_members_in_the_report():
    d = _design(LQR)
    setup, src, res = SW.sweep(d, n=12, scheduler="dask-local:1", progress=False,
                               edit=_flip_first_output)
    verdict, lines = SW.report(setup, src, res)
    text = "\n".join(lines)
    print(text)
    assert verdict == "fail"
    assert "claim checks met by 0/12 (0.0 %)" in text
    assert "[FAIL] V non-increasing: 0/12" in text
    assert "FAIL: " in text.split("worst 5 members")[1]


def test_sweep_on_2_workers_equals_1_worker_and_writes_table_and_figure(tmp_path, capsys):
    """The command on a 2-worker LocalCluster; the same seed on 1 worker (other chunks)
    gives the same table to the last bit; Parquet holds the same table as CSV."""
    out, fig = tmp_path / "sweep.csv", tmp_path / "sweep.png"
    rc = main(["sweep", str(LQR), "--n", "300", "--scheduler", "dask-local:2", "--seed", "4",
               "--x0-box=-3:3,-3:3", "--out", str(out), "--plot", str(fig)])
    text = capsys.readouterr().out
    assert rc == 0, text
    assert "claim checks met by 300/300 (100.0 %)" in text
    assert "2 single-threaded worker process(es)" in text
    assert "region of attraction (estimate): every member in the sampled box passes" in text
    assert fig.stat().st_size > 10_000
    with out.open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 300 and all(r["claim_ok"] == "1" and r["verdict"] == "pass" for r in rows)

    d = _design(LQR)
    setup, _, one = SW.sweep(d, n=300, x0_box="-3:3,-3:3", scheduler="dask-local:1", seed=4,
                             progress=False, chunk=300)
    cols = SW.table(setup, one)
    for name in ("x0_x1", "x0_x2", "steps", "final_error", "peak_u", "v_rise", "settling"):
        mine = np.asarray(cols[name], dtype=float)
        theirs = np.array([float(r[name]) for r in rows])
        assert np.array_equal(mine, theirs, equal_nan=True), name
    pq = pytest.importorskip("pyarrow.parquet")
    SW.write_table(tmp_path / "t.parquet", cols)
    t = pq.read_table(str(tmp_path / "t.parquet")).to_pydict()
    assert t["final_error"] == [float(r["final_error"]) for r in rows]


SPECS = "  checks: {max_control: 415, settle_by: 2.5, settle_band: 0.05}\n"


def test_specs_fail_members_and_undecided_members_are_counted_apart(tmp_path, capsys):
    """simulation.checks decides in the sweep as in `simulate`; a step budget of 1500 leaves
    members undecided: counted apart in the report and the table, never passed."""
    plant = tmp_path / "chain3-specs.yaml"
    plant.write_text(CHAIN3.read_text() + SPECS)
    out = tmp_path / "t.csv"
    rc = main(["sweep", str(plant), "--n", "30", "--scheduler", "dask-local:1", "--max-steps",
               "1500", "--out", str(out)])
    text = capsys.readouterr().out
    assert rc == 1, text
    assert re.search(r"members: [1-9]\d* pass every check, [1-9]\d* fail one, [1-9]\d* undecided",
                     text), text
    assert re.search(r"\[FAIL\] peak control effort: \d+/30 .*; failed by [1-9]", text)
    assert re.search(r"\[FAIL\] settling time: ", text)
    assert re.search(r"\[undecided\] integration: \d+/30 .*; failed by 0, undecided [1-9]", text)
    assert "undecided: " in text and "--max-steps" in text
    with out.open() as fh:
        rows = list(csv.DictReader(fh))
    verdicts = {r["verdict"] for r in rows}
    assert verdicts == {"pass", "fail", "undecided"}
    for r in rows:
        failed = any(r[k] == "1" for k in r if k.startswith("fail_"))
        passed = all(r[k] == "1" for k in r if k.startswith("pass_"))
        assert r["verdict"] == ("fail" if failed else "pass" if passed else "undecided")
        if r["verdict"] == "undecided":
            assert int(r["status"]) == 3 and float(r["t_end"]) < 20
            assert r["pass_integration"] == r["fail_integration"] == "0"
        if float(r["peak_u"]) > 415:
            assert r["fail_peak_control_effort"] == "1" and r["verdict"] == "fail"


@pytest.mark.parametrize("verdict, allow, rc, message", [
    ("pass", False, 0, None), ("fail", True, 1, "failed a check"),
    ("undecided", False, 1, "some are undecided"), ("undecided", True, 0, None)])
def test_exit_status_policy(monkeypatch, capsys, verdict, allow, rc, message):
    monkeypatch.setattr(SW, "sweep_command", lambda *a, **k: verdict)
    assert main(["sweep", str(LQR), *(["--allow-undecided"] if allow else [])]) == rc
    err = capsys.readouterr().err
    assert (message in err) if message else "claim failed" not in err


@pytest.mark.parametrize("env", ["CC", "PATH"])
def test_no_c_compiler_exits_2_before_any_work_or_falls_back(tmp_path, monkeypatch, capsys, env):
    if env == "CC":
        monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
        named = "no-such-cc"
    else:
        monkeypatch.delenv("CC", raising=False)
        monkeypatch.setenv("PATH", str(tmp_path))
        named = "gcc is not found on PATH"
    monkeypatch.chdir(tmp_path)
    for argv in (["sweep", str(LQR), "--out", "t.csv"],
                 ["simulate", str(LQR), "--controller", "c", "--csv", "t.csv"]):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert "needs a C compiler" in err and named in err, err
        assert "apt install gcc" in err and "set CC" in err
        assert "Traceback" not in err and not (tmp_path / "t.csv").exists()
    # simulate --batch has a fallback: the NumPy integrator, said on stderr
    assert main(["simulate", str(LQR), "--batch", "3"]) == 0
    cap = capsys.readouterr()
    assert "The batch runs on the NumPy integrator instead" in cap.err
    assert "batch: 3 members, dopri45" in cap.out


def test_chunks_are_large_and_about_8_per_worker():
    assert SW.chunk_size(100_000, 1) == SW.chunk_size(100_000, 2) == SW.MAX_CHUNK
    assert SW.chunk_size(20_000, 2) == 1250 and SW.chunk_size(5, 2) == 1
