"""Progress on stderr: per derivation step and per proof argument, only for long runs
(here forced with a zero threshold), and never a change in the generated files."""
from __future__ import annotations

import re
from pathlib import Path

import lyapgen.cli as cli
from lyapgen.cli import main

EX = Path(__file__).resolve().parents[2] / "examples"


def _files(d: Path) -> dict:
    return {p.name: p.read_bytes() for p in sorted(d.iterdir())}


def test_steps_and_proof_phases_reported_past_the_threshold(tmp_path, capsys, monkeypatch):
    quiet, loud = tmp_path / "quiet", tmp_path / "loud"
    monkeypatch.setattr(cli, "PROGRESS_AFTER", 1e9)          # a run shorter than the threshold
    assert main(["design", str(EX / "chain3.yaml"), "-o", str(quiet), "--target", "numpy"]) == 0
    assert capsys.readouterr().err == ""                    # prints nothing
    monkeypatch.setattr(cli, "PROGRESS_AFTER", 0.0)
    assert main(["design", str(EX / "chain3.yaml"), "-o", str(loud), "--target", "numpy"]) == 0
    err = capsys.readouterr().err
    lines = err.splitlines()
    steps = [ln for ln in lines if "deriving step" in ln]
    assert [re.search(r"step (\d/\d)", ln).group(1) for ln in steps] == ["1/3", "2/3", "3/3"]
    assert all(re.fullmatch(r"lyapgen: deriving step \d/3 \(\d+\.\d s elapsed\)", ln)
               for ln in steps)
    assert any("proving: exact symbolic identity" in ln for ln in lines)
    assert any("proving: randomised identity test" in ln for ln in lines)
    order = [ln.split(" (")[0] for ln in lines]
    assert order.index("lyapgen: deriving step 3/3") < \
        order.index("lyapgen: proving: exact symbolic identity") < \
        order.index("lyapgen: generating code")
    assert _files(quiet) == _files(loud)


def test_triangular_and_block_designs_report_steps(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(cli, "PROGRESS_AFTER", 0.0)
    for name, n in (("triangular3.yaml", None), ("block2.yaml", 2)):
        assert main(["verify", str(EX / name), "--no-simulate"]) == 0
        err = capsys.readouterr().err
        steps = re.findall(r"deriving step (\d+)/(\d+)", err)
        assert steps and steps[-1][0] == steps[-1][1], (name, err)
        if n is not None:
            assert steps[-1] == (str(n), str(n))


def test_a_measuring_first_derivation_is_labelled(tmp_path, capsys, monkeypatch):
    """Tuning functions with projection on chains of length 2 derive once to measure the
    layers' smoothness: those steps say so, and the design's own steps follow, once each."""
    monkeypatch.setattr(cli, "PROGRESS_AFTER", 0.0)
    plant = EX / "triangular2_tf_projection.yaml"
    assert main(["design", str(plant), "-o", str(tmp_path), "--target", "numpy"]) == 0
    lines = [ln.split(" (")[0] for ln in capsys.readouterr().err.splitlines()]
    probe = [ln for ln in lines if "measuring the layers' smoothness: deriving step" in ln]
    own = [ln for ln in lines if ln.startswith("lyapgen: deriving step")]
    assert [ln[-3:] for ln in probe] == ["1/4", "2/4", "3/4", "4/4"]
    assert [ln[-3:] for ln in own] == ["1/4", "2/4", "3/4", "4/4"]
    assert lines.index(probe[-1]) < lines.index(own[0])
