"""The wheel ships every template and an installed, non-editable copy designs like the source.

Builds the wheel from a copy of the source tree (so no build/ or *.egg-info lands in the
work tree), checks that every file of templates/ is inside it as ``lyapgen/templates/...``
with the same bytes, installs it into a fresh virtual environment, runs that environment's
``lyapgen design`` from a directory outside the repository, and compares the emitted bytes
with ``python -m lyapgen design`` run from the source tree.
"""
from __future__ import annotations

import importlib.util
import os
import shutil
import site
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
IGNORE = shutil.ignore_patterns("__pycache__", "*.pyc", "*.so", "*.o", "*.egg-info", "build",
                                "dist")


def _env(pythonpath=None):
    drop = ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV", "PIP_REQUIRE_VIRTUALENV")
    env = {k: v for k, v in os.environ.items() if k not in drop}
    if pythonpath:
        env["PYTHONPATH"] = str(pythonpath)
    return env


def _run(cmd, cwd, env, timeout=300):
    r = subprocess.run([str(c) for c in cmd], cwd=cwd, env=env, capture_output=True, text=True,
                       timeout=timeout)
    assert r.returncode == 0, f"{cmd} failed ({r.returncode}):\n{r.stdout}\n{r.stderr}"
    return r


def _template_files():
    files = [p for p in sorted((ROOT / "templates").rglob("*"))
             if p.is_file() and "__pycache__" not in p.parts and p.suffix != ".pyc"]
    assert any(p.name.endswith(".jinja") for p in files), "templates/ holds no .jinja file"
    return files


def _build_wheel(tmp: Path) -> Path:
    src = tmp / "src"
    src.mkdir()
    for name in ("pyproject.toml", "README.md", "setup.py", "setup.cfg", "MANIFEST.in", "LICENSE"):
        if (ROOT / name).exists():
            shutil.copy2(ROOT / name, src / name)
    for name in ("lyapgen", "templates"):
        shutil.copytree(ROOT / name, src / name, ignore=IGNORE)
    dist = tmp / "dist"
    cmd = [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", dist, src]
    # Build without isolation when the build backend is already here (no registry needed);
    # otherwise let pip fetch setuptools/wheel into an isolated build environment.
    if importlib.util.find_spec("setuptools") and importlib.util.find_spec("wheel"):
        cmd.insert(4, "--no-build-isolation")
    _run(cmd, cwd=tmp, env=_env())
    wheels = list(dist.glob("lyapgen-*.whl"))
    assert len(wheels) == 1, wheels
    return wheels[0]


def _outer_site_dirs():
    """The directories the running interpreter imports third-party packages from.

    Inside a virtual environment ``--system-site-packages`` would expose the *base*
    interpreter's packages, not this environment's; so the inner venv gets these directories
    by a ``.pth`` file instead. Its own site-packages (with the wheel) stays first on
    ``sys.path``, and ``.pth`` files inside the shared directories (such as the editable
    install's finder hook) are not executed, so the installed copy cannot fall back on the
    source tree.
    """
    dirs = list(site.getsitepackages())
    if site.ENABLE_USER_SITE:
        dirs.append(site.getusersitepackages())
    dirs += [p for p in sys.path if Path(p).name in ("site-packages", "dist-packages")]
    seen, out = set(), []
    for d in dirs:
        if d and Path(d).is_dir() and d not in seen:
            seen.add(d)
            out.append(d)
    return out


def _share_site_packages(vpy, cwd):
    inner = _run([vpy, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                 cwd=cwd, env=_env()).stdout.strip()
    (Path(inner) / "_lyapgen_test_outer_env.pth").write_text(
        "".join(d + "\n" for d in _outer_site_dirs()))


@pytest.mark.slow
def test_wheel_ships_templates_and_installed_copy_matches_source(tmp_path):
    wheel = _build_wheel(tmp_path)

    with zipfile.ZipFile(wheel) as zf:
        names = set(zf.namelist())
        for f in _template_files():
            inside = "lyapgen/templates/" + f.relative_to(ROOT / "templates").as_posix()
            assert inside in names, f"{inside} is missing from {wheel.name}"
            assert zf.read(inside) == f.read_bytes(), f"{inside} differs from {f}"
        assert "lyapgen/cli.py" in names
        entry = next(n for n in names if n.endswith(".dist-info/entry_points.txt"))
        assert "lyapgen = lyapgen.cli:main" in zf.read(entry).decode()

    venv = tmp_path / "venv"
    _run([sys.executable, "-m", "venv", venv], cwd=tmp_path, env=_env())
    bindir = venv / ("Scripts" if os.name == "nt" else "bin")
    vpy = bindir / "python"
    _share_site_packages(vpy, tmp_path)
    _run([vpy, "-m", "pip", "install", "--no-deps", "--no-index", "-q", wheel], cwd=tmp_path,
         env=_env())

    work = tmp_path / "work"          # outside the repository: no source tree to fall back on
    work.mkdir()
    shutil.copy2(ROOT / "examples" / "chain3.yaml", work / "chain3.yaml")

    where = _run([vpy, "-c", "import lyapgen, importlib.resources as r; print(lyapgen.__file__); "
                  "print(r.files('lyapgen.templates'))"], cwd=work, env=_env()).stdout.split()
    assert all(Path(p).resolve().is_relative_to(venv.resolve()) for p in where), where

    installed = work / "installed"
    _run([bindir / "lyapgen", "design", "chain3.yaml", "-o", installed], cwd=work, env=_env())
    source = work / "source"
    _run([sys.executable, "-m", "lyapgen", "design", "chain3.yaml", "-o", source], cwd=work,
         env=_env(pythonpath=ROOT))

    got = {p.name: p.read_bytes() for p in sorted(installed.iterdir())}
    want = {p.name: p.read_bytes() for p in sorted(source.iterdir())}
    assert sorted(got) == ["chain3.c", "chain3.h", "chain3.py"]
    assert got.keys() == want.keys()
    for name in want:
        assert got[name] == want[name], f"{name}: installed output differs from the source tree's"
