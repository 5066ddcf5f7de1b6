"""Multi-input closed loops: every output tracks its own reference, V never increases, and a
controller with one input's sign flipped is caught."""
import dataclasses
from pathlib import Path

import numpy as np
import pytest

from lyapgen.design import design
from lyapgen.plant import load_plant
from lyapgen.sim import checks, make_setup, simulate
from lyapgen.sim.core import generate_controller

ROOT = Path(__file__).resolve().parents[2]


def _run(name, controller="numpy"):
    d = design(load_plant(str(ROOT / "examples" / f"{name}.yaml")))
    return d, simulate(make_setup(d, controller))


@pytest.mark.parametrize("name", ["triangular2", "triangular3"])
def test_each_output_tracks_its_reference_and_V_never_increases(name):
    d, run = _run(name)
    assert run.y.shape[-1] == len(d.plant.outputs) == 2
    tail = slice(int(0.9 * run.t.size), None)
    for k, o in enumerate(d.plant.outputs):
        err = np.abs(run.y[0, tail, k] - run.y_ref[tail, k])
        assert err.max() < 0.02, (o.name, err.max())
    V = run.V[0]
    assert np.all(np.diff(V) <= 1e-9 * max(1.0, V[0]))
    assert V[-1] < 0.02 * V[0]


def _flip(index):
    """Negate input ``index`` in every evaluation path of the module (control and the
    closed_loop the harness integrates)."""
    def edit(text):
        return text + (
            "\n\n_lg_unflipped_control = control\n\n\n"
            "def control(x, xi, r, gains=None):\n"
            "    u = np.array(_lg_unflipped_control(x, xi, r, gains), dtype=float)\n"
            f"    u[..., {index}] = -u[..., {index}]\n"
            "    return u\n"
            "\n\n_lg_unflipped_closed_loop = closed_loop\n\n\n"
            "def closed_loop(x, xi, r, gains=None):\n"
            "    u, xd = _lg_unflipped_closed_loop(x, xi, r, gains)\n"
            "    u = np.array(u, dtype=float)\n"
            f"    u[..., {index}] = -u[..., {index}]\n"
            "    return u, xd\n")
    return edit


@pytest.mark.parametrize("index", [0, 1])
def test_flipping_one_input_is_caught(index):
    d = design(load_plant(str(ROOT / "examples" / "triangular2.yaml")))
    broken = generate_controller(d, "numpy", edit=_flip(index))
    # a short horizon: the flipped loop diverges, V rises within the first second
    setup = dataclasses.replace(make_setup(d, broken), t_final=1.0)
    bad = {c.name: c for c in checks(simulate(setup))}
    assert not bad["V non-increasing"].passed, bad["V non-increasing"].line()
