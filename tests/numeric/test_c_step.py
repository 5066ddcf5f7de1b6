"""The generated C step function in a sampled loop, and single-precision C.

A C main closes the loop at 1 kHz: every period it samples x, calls ``<name>_step``
(u from the sample, then xi advanced by one RK4 step with x and r held), holds u
(zero-order hold) and integrates the plant over the period with ten RK4 substeps.
The trajectory must follow lyapgen.simulate's continuous closed loop to within
``LOOP_TOL`` (the zero-order hold's O(period) error; see ``test_loop_error_is_first_order``).
"""
from __future__ import annotations

import ctypes
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

import lyapgen
from lyapgen.codegen import render

ROOT = Path(__file__).resolve().parents[2]
GCC = shutil.which("gcc")
pytestmark = pytest.mark.skipif(GCC is None, reason="needs gcc")
STRICT = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-Wdouble-promotion"]

MAIN = r"""
#include <math.h>
#include <stdio.h>
#include "@NAME@.h"
typedef @P@_REAL real;

static void plant(double t, const double *x, const double *u, double *dx)
{
    (void)t;
    @PLANT@
}

static void reference(double t, real *r)
{
    (void)t; (void)r;
    @REFERENCE@
}

int main(void)
{
    const double period = @PERIOD@;
    const long steps = @STEPS@, every = @EVERY@;
    const int sub = 10;
    double x[@P@_N_STATES] = { @X0@ };
    real xi[@P@_N_CONTROLLER_STATES] = @P@_XI0;
    const real gains[@P@_N_GAINS] = @P@_DEFAULT_GAINS;
    long k;
    int i, j;
    for (k = 0; k <= steps; ++k) {
        const double t = (double)k * period;
        real xs[@P@_N_STATES], r[@P@_N_REFERENCE + 1], u[@P@_N_INPUTS];
        double ud[@P@_N_INPUTS];
        if (k % every == 0) {
            printf("%.17g", t);
            for (i = 0; i < @P@_N_STATES; ++i) printf(" %.17g", x[i]);
            for (i = 0; i < @P@_N_CONTROLLER_STATES; ++i) printf(" %.17g", (double)xi[i]);
            printf("\n");
        }
        if (k == steps) break;
        for (i = 0; i < @P@_N_STATES; ++i) xs[i] = (real)x[i];
        reference(t, r);
        @NAME@_step(xs, xi, r, gains, (real)period, u);
        for (i = 0; i < @P@_N_INPUTS; ++i) ud[i] = (double)u[i];
        for (j = 0; j < sub; ++j) {
            const double h = period / sub, s = t + j * h;
            double k1[@P@_N_STATES], k2[@P@_N_STATES], k3[@P@_N_STATES], k4[@P@_N_STATES];
            double y[@P@_N_STATES];
            plant(s, x, ud, k1);
            for (i = 0; i < @P@_N_STATES; ++i) y[i] = x[i] + 0.5 * h * k1[i];
            plant(s + 0.5 * h, y, ud, k2);
            for (i = 0; i < @P@_N_STATES; ++i) y[i] = x[i] + 0.5 * h * k2[i];
            plant(s + 0.5 * h, y, ud, k3);
            for (i = 0; i < @P@_N_STATES; ++i) y[i] = x[i] + h * k3[i];
            plant(s + h, y, ud, k4);
            for (i = 0; i < @P@_N_STATES; ++i)
                x[i] += h / 6.0 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]);
        }
    }
    return 0;
}
"""

# Hand-written plant models (the true parameters of each file's simulation block) and r(t).
CASES = {
    "mrac_second_order": dict(
        plant="dx[0] = x[1]; dx[1] = 1.0 * x[0] - 0.5 * x[1] + 2.0 * u[0];",
        reference="r[0] = (real)(sin(0.5 * t) + 0.5 * sin(1.3 * t));"),
    "adaptive2": dict(
        plant="dx[0] = x[1] + x[0] * x[0]; dx[1] = u[0] + sin(x[0]) - 0.5 * x[0] * x[1];",
        reference=""),
}
# max |x - x_continuous| / max |x| over the run at 1 kHz; the runs give 9.4e-4
# (mrac_second_order) and 2.3e-3 (adaptive2), halving with the period
LOOP_TOL = 3e-3


def _loop(tmp: Path, name: str, precision: str, period: float = 1e-3) -> np.ndarray:
    d = lyapgen.design(ROOT / "examples" / f"{name}.yaml")
    _, files = render(d, "c", precision)
    work = tmp / f"{name}-{precision}-{period:g}"
    work.mkdir()
    for fname, text in files.items():
        (work / fname).write_text(text)
    spec = d.plant.simulation
    tf = float(spec.t_final)
    steps = int(round(tf / period))
    every = int(round(0.01 / period))
    case = CASES[name]
    src = (MAIN.replace("@NAME@", name).replace("@P@", name.upper())
           .replace("@PLANT@", case["plant"]).replace("@REFERENCE@", case["reference"])
           .replace("@PERIOD@", repr(period)).replace("@STEPS@", str(steps))
           .replace("@EVERY@", str(every))
           .replace("@X0@", ", ".join(repr(float(v)) for v in spec.x0)))
    (work / "main.c").write_text(src)
    exe = work / "loop"
    subprocess.run([GCC, *STRICT, "-I", str(work), str(work / "main.c"), str(work / f"{name}.c"),
                    "-o", str(exe), "-lm"], check=True, capture_output=True, text=True)
    out = subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout
    return np.array([[float(v) for v in line.split()] for line in out.splitlines()])


@pytest.fixture(scope="module")
def continuous():
    runs = {}
    for name in CASES:
        d = lyapgen.design(ROOT / "examples" / f"{name}.yaml")
        tf = float(d.plant.simulation.t_final)
        runs[name] = lyapgen.simulate(d, samples=int(round(tf / 0.01)) + 1)
    return runs


@pytest.mark.parametrize("name", list(CASES))
def test_1khz_loop_follows_the_continuous_closed_loop(name, tmp_path, continuous):
    run = continuous[name]
    a = _loop(tmp_path, name, "double")
    assert a.shape[0] == run.t.size and np.allclose(a[:, 0], run.t)
    n = run.x.shape[1]
    err = np.abs(a[:, 1:1 + n] - run.x).max() / np.abs(run.x).max()
    xi_err = np.abs(a[:, 1 + n:] - run.xi).max() / max(1.0, float(np.abs(run.xi).max()))
    assert err < LOOP_TOL, err
    assert xi_err < 2 * LOOP_TOL, xi_err


def test_loop_error_is_first_order(tmp_path, continuous):
    """Halving the period halves the error (ZOH, x held over the step): the C loop converges
    to the continuous one, so the match above is not a coincidence of one rate."""
    run = continuous["mrac_second_order"]
    n = run.x.shape[1]
    e1 = np.abs(_loop(tmp_path, "mrac_second_order", "double", 1e-3)[:, 1:1 + n] - run.x).max()
    e2 = np.abs(_loop(tmp_path, "mrac_second_order", "double", 5e-4)[:, 1:1 + n] - run.x).max()
    assert 1.6 < e1 / e2 < 2.5, (e1, e2)


@pytest.mark.parametrize("name", list(CASES))
def test_single_precision_loop_matches_double(name, tmp_path):
    """The float controller in the same loop (plant in double): 5e-5 and 1.3e-5 apart after
    40 000 and 15 000 steps, against the loop's own 1e-3 discretisation error."""
    a = _loop(tmp_path, name, "double")
    b = _loop(tmp_path, name, "single")
    scale = max(1.0, float(np.abs(a[:, 1:]).max()))
    assert np.abs(a[:, 1:] - b[:, 1:]).max() < 2e-4 * scale


def _shared(tmp: Path, d, precision: str):
    _, files = render(d, "c", precision)
    name = d.plant.name
    for fname, text in files.items():
        (tmp / fname).write_text(text)
    lib = tmp / f"lib{name}_{precision}.so"
    subprocess.run([GCC, *STRICT, "-fPIC", "-shared", str(tmp / f"{name}.c"), "-o", str(lib),
                    "-lm"], check=True, capture_output=True, text=True)
    return ctypes.CDLL(str(lib))


@pytest.mark.parametrize("name", ["chain3", "arm2", "mrac_second_order"])
def test_single_precision_law_matches_double_pointwise(name, tmp_path):
    """u from the float code at 200 random points (|x|, |xi|, |r| <= 1) agrees with the double
    code to float accuracy: max |u_f - u_d| <= 1e-5 max |u_d| (float's unit roundoff is 6e-8)."""
    d = lyapgen.design(ROOT / "examples" / f"{name}.yaml")
    libd, libf = _shared(tmp_path, d, "double"), _shared(tmp_path, d, "single")
    n, m, nr, k = len(d.states), len(d.controller_states), len(d.reference), len(d.inputs)
    rng = np.random.default_rng(1)
    rows = 200
    x, xi, r = (rng.uniform(-1, 1, (rows, s)) for s in (n, max(m, 1), max(nr, 1)))
    ud, uf = np.zeros((rows, k)), np.zeros((rows, k), np.float32)

    def ptr(a, t):
        return a.ctypes.data_as(ctypes.POINTER(t))
    dbl, flt = ctypes.c_double, ctypes.c_float
    cnt = ctypes.c_size_t(rows)
    getattr(libd, f"{name}_control_batch")(cnt, ptr(x, dbl), ptr(xi, dbl), ptr(r, dbl), None,
                                           ptr(ud, dbl))
    xf, xif, rf = (np.ascontiguousarray(a, np.float32) for a in (x, xi, r))
    getattr(libf, f"{name}_control_batch")(cnt, ptr(xf, flt), ptr(xif, flt), ptr(rf, flt), None,
                                           ptr(uf, flt))
    assert np.all(np.isfinite(ud))
    assert np.abs(uf - ud).max() <= 1e-5 * np.abs(ud).max()


@pytest.mark.slow
@pytest.mark.parametrize("precision", ["double", "single"])
def test_every_example_compiles_strictly(precision, tmp_path):
    """Every bundled example's C, in both precisions, compiles with -Wdouble-promotion -Werror."""
    sources = []
    for path in sorted((ROOT / "examples").glob("*.yaml")):
        d = lyapgen.design(path)
        _, files = render(d, "c", precision)
        for fname, text in files.items():
            (tmp_path / fname).write_text(text)
        sources.append(str(tmp_path / f"{d.plant.name}.c"))
    r = subprocess.run([GCC, *STRICT, "-fsyntax-only", *sources], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[:3000]
