"""generated/ is exactly what `lyapgen design` emits today, and emission is deterministic."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from lyapgen.codegen import render
from lyapgen.design import design
from lyapgen.plant import load_plant

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = sorted((ROOT / "examples").glob("*.yaml"))


@pytest.mark.parametrize("path", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_generated_matches_design(path):
    plant = load_plant(path)
    _, files = render(design(plant))
    for name, text in files.items():
        committed = ROOT / "generated" / name
        assert committed.exists(), f"generated/{name} is missing: run lyapgen design {path.name}"
        assert committed.read_bytes() == text.encode(), (
            f"generated/{name} is out of date: run `lyapgen design examples/{path.name}`")


def test_no_stray_generated_files():
    names = {load_plant(p).name for p in EXAMPLES}
    for f in (ROOT / "generated").iterdir():
        if f.name in ("__init__.py", "__pycache__"):
            continue
        assert f.stem in names, f"generated/{f.name} has no example plant"


def test_check_flag_reports_changes(tmp_path):
    plant = ROOT / "examples" / "chain3.yaml"
    cmd = [sys.executable, "-m", "lyapgen", "design", str(plant), "-o", str(tmp_path)]
    assert subprocess.run(cmd + ["--check"], capture_output=True).returncode == 1
    assert not any(tmp_path.iterdir()), "--check must not write"
    assert subprocess.run(cmd, capture_output=True).returncode == 0
    first = {f.name: (f.read_bytes(), f.stat().st_mtime_ns) for f in tmp_path.iterdir()}
    assert subprocess.run(cmd + ["--check"], capture_output=True).returncode == 0
    assert subprocess.run(cmd, capture_output=True).returncode == 0
    again = {f.name: (f.read_bytes(), f.stat().st_mtime_ns) for f in tmp_path.iterdir()}
    assert again == first, "unchanged files must not be rewritten"


@pytest.mark.parametrize("name", ["chain3", "adaptive2"])
def test_hash_seed_independence(tmp_path, name):
    outs = []
    for seed in ("0", "12345"):
        out = tmp_path / seed
        env = dict(os.environ, PYTHONHASHSEED=seed)
        subprocess.run([sys.executable, "-m", "lyapgen", "design", str(ROOT / "examples" / f"{name}.yaml"),
                        "-o", str(out)], check=True, capture_output=True, env=env)
        outs.append({f.name: f.read_bytes() for f in out.iterdir()})
    assert outs[0] == outs[1]


def test_generated_is_importable_as_a_package():
    import importlib

    import numpy as np
    for path in EXAMPLES[:3]:
        name = load_plant(path).name
        mod = importlib.import_module(f"generated.{name}")
        x = np.zeros(len(mod.STATES))
        xi = np.array(mod.XI0)
        r = np.zeros(len(mod.REFERENCE))
        assert mod.control(x, xi, r).shape == (len(mod.INPUTS),)
