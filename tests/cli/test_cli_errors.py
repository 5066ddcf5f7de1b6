"""The command line's exit statuses (docs/cli.md) and its promise to leave DIR alone on failure.

Every run is a real ``python -m lyapgen`` subprocess, started outside the repository. Each
bad plant is named ``chain3`` like the example, so a run that wrote anything would overwrite
the files generated from the good one; the output directory's bytes and mtimes are compared
before and after.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "chain3.yaml"
GOOD = EXAMPLE.read_text()


def run(*args, cwd):
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    return subprocess.run([sys.executable, "-m", "lyapgen", *map(str, args)], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=120)


def snapshot(directory: Path) -> dict:
    """Every entry under ``directory``: relative path -> (bytes or None for a dir, mtime_ns)."""
    if not directory.exists():
        return {}
    out = {".": (None, directory.stat().st_mtime_ns)}
    for p in sorted(directory.rglob("*")):
        st = p.stat()
        out[str(p.relative_to(directory))] = (p.read_bytes() if p.is_file() else None,
                                              st.st_mtime_ns)
    return out


@pytest.fixture(scope="module")
def generated(tmp_path_factory):
    """An output directory holding the design of examples/chain3.yaml."""
    d = tmp_path_factory.mktemp("generated")
    r = run("design", EXAMPLE, "-o", d, cwd=d.parent)
    assert r.returncode == 0, r.stderr
    assert sorted(p.name for p in d.iterdir()) == ["chain3.c", "chain3.h", "chain3.py"]
    return d


@pytest.fixture
def outdir(generated, tmp_path):
    d = tmp_path / "out"
    shutil.copytree(generated, d)          # copy2: mtimes preserved
    return d


def bad(old: str, new: str) -> str:
    assert GOOD.count(old) == 1, old
    return GOOD.replace(old, new)


def line_of(text: str, fragment: str) -> int:
    return next(i + 1 for i, line in enumerate(text.splitlines()) if fragment in line)


# name -> (plant text, YAML path, text on the expected line, message fragment)
CASES = {
    "invalid_yaml": (bad("output: x1", "output: x1: x2"), "", "output: x1: x2",
                     "not valid YAML: mapping values are not allowed here"),
    "missing_key": (bad("inputs: [u]\n", ""), "inputs", "name: chain3", "missing key 'inputs'"),
    "unknown_key": (bad("output: x1", "outptu: x1"), "outptu", "outptu",
                    "unknown key 'outptu'; did you mean 'output'?"),
    "undeclared_symbol": (bad("x2: x3 + theta*x2**2", "x2: x3 + k*x2**2"), "dynamics.x2",
                          "x2: x3 + k", "name 'k' is not declared"),
    "forbidden_construct": (bad("x2: x3 + theta*x2**2", "x2: x3 + x2.real"), "dynamics.x2",
                            "x2.real", "attribute access"),
    "duplicate_name": (bad("inputs: [u]", "inputs: [x3]"), "inputs[0]", "inputs: [x3]",
                       "declared twice"),
    "wrong_type": (bad("t_final: 20", "t_final: yes"), "simulation.t_final", "t_final: yes",
                   "expected a number, got the boolean True"),
    "bad_gain": (bad("c: [2, 2, 2]", "c: [2, -2, 2]"), "design.gains.c[1]", "c: [2, -2, 2]",
                 "gain c must be positive"),
    "bad_parameter": (bad("nominal: 0.0", "nominal: 0.0\n    sign: upward"),
                      "parameters.theta.sign",
                      "sign: upward", "sign must be 'positive' or 'negative'"),
    "bad_simulation": (bad("x0: [0.5, 0, 0]", "x0: [0.5, 0]"), "simulation.x0", "x0: [0.5, 0]",
                       "x0 needs 3 values"),
    "huge_exponent": (bad("x2: x3 + theta*x2**2", "x2: x3 + theta*x2**999999999"), "dynamics.x2",
                      "x2**999999999", "too large"),
    "structure": (bad("x1: x2 + theta*x1**2", "x1: x2 + theta*x1**2 + x3"), "dynamics.x1",
                  "x1: x2 + theta", "x1' depends on x3, so the plant is not in strict-feedback "
                                    "form"),
    "nonlinear_parameter": (bad("x1: x2 + theta*x1**2", "x1: x2 + theta**2*x1**2"), "dynamics.x1",
                            "x1: x2 + theta", "enters x1' nonlinearly"),
    "bad_name": (bad("name: chain3", "name: ../chain3"), "name", "name: ../chain3",
                 "must be a Python identifier"),
    "yaml_tag": (bad("t_final: 20", "t_final: !!python/object/apply:os.system ['true']"),
                 "simulation.t_final", "t_final: !!python", "YAML tag"),
}


def check_refusal(r, plant_file: Path, text: str, path: str, on_line: str, fragment: str):
    assert r.returncode == 2, (r.returncode, r.stdout, r.stderr)
    line = line_of(text, on_line)
    where = f"{plant_file}:{line}: {path} (line {line}): " if path else f"{plant_file}:{line}: "
    assert f"lyapgen: error: {where}" in r.stderr, r.stderr
    assert fragment in r.stderr, r.stderr
    assert "Traceback" not in r.stderr
    assert r.stdout == "", r.stdout          # the message goes to stderr; no partial summary


VERIFY_CASES = ("invalid_yaml", "undeclared_symbol", "structure", "bad_gain")


@pytest.fixture(scope="module")
def refusals(generated, tmp_path_factory):
    """Run every bad plant through ``design -o DIR`` (and some through ``verify``) at once.

    Each design run gets its own copy of the generated directory, snapshotted before and
    after. The subprocesses run concurrently only to keep the suite fast.
    """
    jobs = {}
    for case in CASES:
        work = tmp_path_factory.mktemp(case)
        plant_file = work / "chain3.yaml"
        plant_file.write_text(CASES[case][0])
        out = work / "out"
        shutil.copytree(generated, out)
        jobs[("design", case)] = (work, plant_file, out, ("design", plant_file, "-o", out))
        if case in VERIFY_CASES:
            vwork = tmp_path_factory.mktemp(case + "_verify")
            vfile = vwork / "plant.yaml"
            vfile.write_text(CASES[case][0])
            jobs[("verify", case)] = (vwork, vfile, None, ("verify", vfile, "--no-simulate"))
    before = {k: snapshot(j[2]) if j[2] else None for k, j in jobs.items()}
    with ThreadPoolExecutor(max_workers=4) as pool:
        futures = {k: pool.submit(run, *j[3], cwd=j[0]) for k, j in jobs.items()}
        results = {k: f.result() for k, f in futures.items()}
    return {k: (results[k], jobs[k][0], jobs[k][1], before[k], snapshot(jobs[k][2]) if jobs[k][2]
                else None) for k in jobs}


@pytest.mark.parametrize("case", sorted(CASES))
def test_design_refuses_and_leaves_dir_untouched(case, refusals):
    text, path, on_line, fragment = CASES[case]
    r, work, plant_file, before, after = refusals[("design", case)]
    check_refusal(r, plant_file, text, path, on_line, fragment)
    assert after == before
    assert sorted(p.name for p in work.iterdir()) == ["chain3.yaml", "out"]


@pytest.mark.parametrize("case", VERIFY_CASES)
def test_verify_refuses(case, refusals):
    text, path, on_line, fragment = CASES[case]
    r, work, plant_file, _, _ = refusals[("verify", case)]
    check_refusal(r, plant_file, text, path, on_line, fragment)
    assert sorted(p.name for p in work.iterdir()) == ["plant.yaml"]


def test_refusal_into_a_new_directory_creates_nothing(tmp_path):
    text, *_ = CASES["structure"]
    plant_file = tmp_path / "chain3.yaml"
    plant_file.write_text(text)
    r = run("design", plant_file, "-o", tmp_path / "new" / "dir", cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    assert not (tmp_path / "new").exists()


def test_injection_is_refused_and_never_runs(outdir, tmp_path):
    canary = tmp_path / "pwned"
    text = bad("x2: x3 + theta*x2**2", f"x2: __import__('os').system('touch {canary}')")
    plant_file = tmp_path / "chain3.yaml"
    plant_file.write_text(text)
    before = snapshot(outdir)
    for args in (("design", plant_file, "-o", outdir), ("verify", plant_file, "--no-simulate")):
        r = run(*args, cwd=tmp_path)
        assert r.returncode == 2, r.stderr
        assert "dynamics.x2" in r.stderr and "only calls of the functions" in r.stderr
    assert not canary.exists()
    assert snapshot(outdir) == before


def test_unreadable_plant_files(outdir, tmp_path):
    fragments = {"missing": "cannot read the plant file", "directory": "is a directory",
                 "not_utf8": "not UTF-8", "empty": "the file is empty"}
    targets = {k: tmp_path / k / "chain3.yaml" for k in fragments}
    for target in targets.values():
        target.parent.mkdir()
    targets["directory"].mkdir()
    targets["not_utf8"].write_bytes(b"name: chain3\xff\n")
    targets["empty"].write_text("")
    before = snapshot(outdir)
    with ThreadPoolExecutor(max_workers=4) as pool:
        results = dict(zip(targets, pool.map(
            lambda t: run("design", t, "-o", outdir, cwd=tmp_path), targets.values())))
    for k, r in results.items():
        assert r.returncode == 2, (k, r.stdout, r.stderr)
        assert f"lyapgen: error: {targets[k]}" in r.stderr and fragments[k] in r.stderr, r.stderr
    assert snapshot(outdir) == before


def test_exit_0_and_rerun_changes_nothing(outdir, tmp_path):
    before = snapshot(outdir)
    r = run("design", EXAMPLE, "-o", outdir, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "tuning_functions" in r.stdout
    assert snapshot(outdir) == before       # same bytes: nothing rewritten (mtimes kept)


def test_exit_1_check_reports_stale_dir_without_writing(outdir, tmp_path):
    stale = outdir / "chain3.py"
    stale.write_text(stale.read_text() + "# edited by hand\n")
    before = snapshot(outdir)
    r = run("design", EXAMPLE, "-o", outdir, "--check", cwd=tmp_path)
    assert r.returncode == 1, (r.stdout, r.stderr)
    assert "out of date" in r.stderr and "chain3.py" in r.stderr
    assert snapshot(outdir) == before


def test_help_and_usage_errors(tmp_path):
    argv = [("--help",), ("design", "--help"), (), ("design",), ("frobnicate", "x.yaml")]
    with ThreadPoolExecutor(max_workers=4) as pool:
        main_help, design_help, none, no_plant, unknown = pool.map(
            lambda a: run(*a, cwd=tmp_path), argv)
    assert main_help.returncode == 0
    assert all(w in main_help.stdout for w in ("design", "verify", "simulate"))
    assert design_help.returncode == 0 and "--check" in design_help.stdout
    for r in (none, no_plant, unknown):
        assert r.returncode == 2 and "usage" in r.stderr
    assert list(tmp_path.iterdir()) == []
