"""An unexpected exception is reported as an internal error (exit 3), never as a failed claim."""
import importlib
from pathlib import Path

from lyapgen import cli

# the package (lyapgen.design is the API function)
design_pkg = importlib.import_module("lyapgen.design")

ROOT = Path(__file__).resolve().parents[2]


def test_internal_error_exit_3(monkeypatch, tmp_path, capsys):
    def broken(plant):
        raise RuntimeError("boom")
    monkeypatch.setattr(design_pkg, "design", broken)
    status = cli.main(["design", str(ROOT / "examples" / "chain3.yaml"), "-o", str(tmp_path)])
    assert status == 3
    err = capsys.readouterr().err
    assert "internal error (RuntimeError: boom)" in err
    assert not any(tmp_path.iterdir())
