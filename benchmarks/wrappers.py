"""NumPy control / xi_dot as wrappers over closed_loop against bodies of their own.

For the benchmark chain (``_common.chain``: x_i' = x_{i+1} + θ x_i², θ unknown, tracking)
of each order n this builds the ControllerIR once and renders the NumPy module in two
layouts: ``separate`` (``render_numpy(ir, layout="separate")``: control, xi_dot and
closed_loop each with the law printed in full) and ``wrapped`` (``layout="shared"``:
control and xi_dot call closed_loop and return its part; what ``render.numpy_layout``
picks past its threshold). It prints one table:

* ops: the operations of closed_loop, control, xi_dot (the wrappers compute closed_loop's);
* auto: the layout ``render_numpy`` picks by default at this n;
* MB, render: the module's size and the CPU time of ``render_numpy`` in each layout (best
  of ``--repeat``);
* control / xi_dot, point: µs per call on one state (the Python-float path); batch: ns per
  state on ``--states`` states drawn small (|x|, |ξ|, |r| ≤ 0.1); separate, wrapped and
  the change. CPU time (``time.process_time``), best of ``--repeat`` rounds, the two
  layouts interleaved so that both share one machine load;
* max rel Δ: max |Δ|/max |.| between the layouts' u and ξ' (the functions' IRs may group
  a sum otherwise, so equal to rounding, not bit for bit).

    python benchmarks/wrappers.py                  # n = 4..8
    python benchmarks/wrappers.py --n 6 7 --states 20000 --repeat 7
"""
from __future__ import annotations

import argparse
import gc
import importlib
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from _common import chain  # noqa: E402

from lyapgen.codegen import load_module  # noqa: E402
from lyapgen.codegen.ir import build_ir  # noqa: E402
from lyapgen.design import design  # noqa: E402

render = importlib.import_module("lyapgen.codegen.render")
LAYOUTS = ("separate", "shared")


def cpu(fn, *args, runs=1):
    """The best CPU time of ``runs`` calls of fn(*args)."""
    best = float("inf")
    for _ in range(runs):
        t = time.process_time()
        fn(*args)
        best = min(best, time.process_time() - t)
    return best


def row(n, states, repeat, tmp):
    ir = build_ir(design(chain(n)))
    mods, size, t_render = {}, {}, {}
    for lay in LAYOUTS:
        best, text = float("inf"), None
        for _ in range(repeat):
            gc.collect()
            t = time.process_time()
            text = render.render_numpy(ir, layout=lay)
            best = min(best, time.process_time() - t)
        path = Path(tmp) / lay / f"{ir.name}.py"
        path.parent.mkdir(exist_ok=True)
        path.write_text(text)
        mods[lay], size[lay], t_render[lay] = load_module(path), len(text) / 1e6, best
    rng = np.random.default_rng(3)
    x = rng.uniform(-0.1, 0.1, (states, len(ir.states)))
    xi = rng.uniform(-0.1, 0.1, (states, len(ir.controller_states)))
    r = rng.uniform(-0.1, 0.1, (states, len(ir.reference)))
    dev = 0.0
    for name in ("control", "xi_dot"):
        a, b = (getattr(mods[lay], name)(x, xi, r) for lay in LAYOUTS)
        dev = max(dev, float(np.max(np.abs(a - b)) / max(np.max(np.abs(a)), 1e-300)))
    times = {}
    point_runs = max(5, int(2e5 / max(ir.closed_loop.ops, 1)))
    for _ in range(repeat):
        for name in ("control", "xi_dot"):
            for lay in LAYOUTS:
                fn = getattr(mods[lay], name)
                tp = cpu(fn, x[0], xi[0], r[0], runs=point_runs)
                tb = cpu(fn, x, xi, r)
                for key, t in (((name, "point", lay), tp), ((name, "batch", lay), tb)):
                    times[key] = min(times.get(key, float("inf")), t)
    cl, c, xd = ir.closed_loop, ir.function("control"), ir.function("xi_dot")
    auto = ",".join(sorted(render.numpy_layout(ir))) or "separate"
    cols = [str(n), f"{cl.ops}/{c.ops}/{xd.ops}", auto,
            f"{size['separate']:.2f} / {size['shared']:.2f}",
            f"{t_render['separate']:.2f} / {t_render['shared']:.2f} s"]
    for name in ("control", "xi_dot"):
        for kind, scale, unit in (("point", 1e6, " µs"), ("batch", 1e9 / states, " ns")):
            s, w = times[(name, kind, "separate")], times[(name, kind, "shared")]
            cols.append(f"{s * scale:.1f} / {w * scale:.1f}{unit} ({100 * (w / s - 1):+.0f} %)")
    cols.append(f"{dev:.1e}")
    return cols


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, nargs="+", default=[4, 5, 6, 7, 8])
    ap.add_argument("--states", type=int, default=10_000, help="batch size (10⁴)")
    ap.add_argument("--repeat", type=int, default=5, help="rounds, best kept (5)")
    a = ap.parse_args(argv)
    head = ("n", "ops cl/u/ξ'", "auto", "MB sep / wr", "render sep / wr",
            "control point", "control batch", "xi_dot point", "xi_dot batch", "max rel Δ")
    print(" | ".join(head))
    print(" | ".join("---" for _ in head))
    with tempfile.TemporaryDirectory() as tmp:
        for n in a.n:
            Path(tmp, str(n)).mkdir()
            print(" | ".join(row(n, a.states, a.repeat, Path(tmp, str(n)))), flush=True)


if __name__ == "__main__":
    main()
