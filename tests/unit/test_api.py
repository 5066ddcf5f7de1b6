"""The Python API (lyapgen.api re-exported by lyapgen): docstring examples, names, import cost."""
import doctest
import importlib
import subprocess
import sys
from pathlib import Path

import pytest

import lyapgen
import lyapgen.api

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("module", [lyapgen, lyapgen.api], ids=["lyapgen", "lyapgen.api"])
def test_docstring_examples_run(module, monkeypatch):
    """Every docstring example of the API runs and prints what it shows (paths: the repo root)."""
    monkeypatch.chdir(ROOT)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS, report=True)
    assert result.attempted > 0
    assert result.failed == 0


def test_every_public_function_has_an_example():
    for name in lyapgen.api.__all__:
        doc = getattr(lyapgen.api, name).__doc__ or ""
        if name in ("Simulation", "to_control"):
            continue
        assert "Examples\n    --------" in doc and ">>>" in doc, name


@pytest.mark.parametrize("package", ["lyapgen", "lyapgen.plant", "lyapgen.design",
                                     "lyapgen.codegen", "lyapgen.sim", "lyapgen.verify"])
def test_all_names_exist(package):
    mod = importlib.import_module(package)
    assert mod.__all__
    for name in mod.__all__:
        assert hasattr(mod, name), f"{package}.__all__ names {name}, which it does not define"


def test_facade_functions_survive_subpackage_imports():
    """lyapgen.design / lyapgen.verify stay the API functions after their packages load."""
    import lyapgen.design.result  # noqa: F401
    import lyapgen.verify.evaluate  # noqa: F401
    assert lyapgen.design is lyapgen.api.design
    assert lyapgen.verify is lyapgen.api.verify
    assert importlib.import_module("lyapgen.design").design is not lyapgen.api.design
    from lyapgen.design import Design  # the package is still importable by name
    assert Design.__module__ == "lyapgen.design.result"


def test_import_is_cheap():
    """`import lyapgen` loads neither SymPy nor NumPy nor any design machinery."""
    code = ("import sys, lyapgen; heavy = [m for m in ('sympy', 'numpy', 'symengine', 'jinja2', "
            "'yaml', 'lyapgen.design', 'lyapgen.plant') if m in sys.modules]; print(heavy)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_design_accepts_plant_or_path():
    plant = lyapgen.load_plant(ROOT / "examples" / "lqr_double_integrator.yaml")
    a = lyapgen.design(plant)
    b = lyapgen.design(str(ROOT / "examples" / "lqr_double_integrator.yaml"))
    assert a.control == b.control
    with pytest.raises(TypeError, match="Plant or the path"):
        lyapgen.design(42)


def test_bad_file_is_a_plant_error(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: bad\nstates: [x]\n")
    with pytest.raises(lyapgen.PlantError, match="bad.yaml"):
        lyapgen.design(bad)


def test_simulate_overrides(monkeypatch):
    monkeypatch.chdir(ROOT)
    d = lyapgen.design("examples/lqr_double_integrator.yaml")
    run = lyapgen.simulate(d, x0=[2.0, 0.0], samples=101)
    assert run.t.shape == (101,) and run.x.shape == (101, 2)
    assert run.x[0].tolist() == [2.0, 0.0]
    assert run.passed and "Simulation lqr_double_integrator" in repr(run)
    with pytest.raises(ValueError, match="unknown parameter"):
        lyapgen.simulate(d, parameters={"nope": 1.0})
