"""Proof time of the projection (boundary-layer) designs: ``verify(design, points=2)``.

For each case below this designs the plant and proves its claim (the exact identity, the
randomised one, every slack term's sign argument, every invariant box of θ̂), and prints
one row: the design time and the proof's wall and CPU seconds, and whether it was proven.
Each case runs in a fresh interpreter (no cache shared between cases) under a time cap
(``--cap``, default 300 s; past it the cell shows "> cap").

* ``tri (2,2)``, ``tri (3,1)``, ``tri (1,2,2)``: triangular chains (chain j: x_j1' = x_j2 +
  θ x_j1², …, x_jρ' = (2 + cos x_j1)u_j + Σ_{k<j} x_k1 u_k + θ x_jρ²) with
  ``adaptive_backstepping`` and ``modification: projection``, every unknown bounded
  [-1, 2]; one θ shared by the chains except for (3,1) (as tests/symbolic/
  test_triangular_robust.py);
* ``tf n``: the single chain x_i' = x_{i+1} + θ x_i², x_n' = u + θ x_n² with
  ``tuning_functions`` and projection (θ ∈ [-1, 2]);
* ``ab n``: the same chain with ``adaptive_backstepping`` and projection.

With ``--tree DIR`` every case is also measured for the lyapgen source tree DIR (a
checkout of another commit, run with ``PYTHONPATH=DIR``), interleaved with this one, so
that before and after share one machine load:

    python benchmarks/proofs.py                              # every case, this tree
    python benchmarks/proofs.py --tree /tmp/base             # before (DIR) / after columns
    python benchmarks/proofs.py --case "tri (3,1)" "tf 4"

Goal on the 2-core reference machine (issue 12): tri (3,1) and tf 4 each proven in under
~10 s.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PROJ = "  adaptation: {modification: projection}\n"


def chains_text(lengths, shared) -> str:
    """The triangular plant file (tests/symbolic/test_triangular.py's chains, bounded)."""
    states, dyn, params = [], [], []
    for j, rho in enumerate(lengths, 1):
        th = "theta" if shared else f"theta{j}"
        if th not in params:
            params.append(th)
        for i in range(1, rho + 1):
            x = f"x{j}{i}"
            states.append(x)
            if i < rho:
                dyn.append(f"  {x}: x{j}{i + 1} + {th}*{x}**2")
            else:
                earlier = "".join(f" + x{k}1*u{k}" for k in range(1, j))
                dyn.append(f"  {x}: (2 + cos(x{j}1))*u{j}{earlier} + {th}*{x}**2")
    m = len(lengths)
    ptxt = "".join(f"  {p}: {{unknown: true, nominal: 0.1, bounds: [-1, 2]}}\n" for p in params)
    return (f"name: tri\nstates: [{', '.join(states)}]\n"
            f"inputs: [{', '.join(f'u{j}' for j in range(1, m + 1))}]\n"
            f"parameters:\n{ptxt}dynamics:\n" + "\n".join(dyn) +
            f"\noutput: [{', '.join(f'x{j}1' for j in range(1, m + 1))}]\n"
            f"design:\n  method: adaptive_backstepping\n{PROJ}")


def chain_text(n, method) -> str:
    dyn = "\n".join(f"  x{i + 1}: {'x%d' % (i + 2) if i < n - 1 else 'u'} + theta*x{i + 1}**2"
                    for i in range(n))
    return (f"name: chainb\nstates: [{', '.join(f'x{i + 1}' for i in range(n))}]\n"
            f"inputs: [u]\nparameters:\n  theta: {{unknown: true, nominal: 0.1, "
            f"bounds: [-1, 2]}}\ndynamics:\n{dyn}\noutput: x1\n"
            f"design:\n  method: {method}\n{PROJ}")


CASES = {
    "tri (2,2)": lambda: chains_text((2, 2), True),
    "tri (3,1)": lambda: chains_text((3, 1), False),
    "tri (1,2,2)": lambda: chains_text((1, 2, 2), True),
    **{f"tf {n}": (lambda n=n: chain_text(n, "tuning_functions")) for n in (2, 3, 4)},
    **{f"ab {n}": (lambda n=n: chain_text(n, "adaptive_backstepping")) for n in (3, 4)},
}


def worker(case: str) -> None:
    """Design and prove one case with whichever lyapgen is importable; print JSON."""
    from lyapgen.design import design
    from lyapgen.plant import plant_from_text
    from lyapgen.verify import verify
    t0 = time.perf_counter()
    d = design(plant_from_text(CASES[case](), "bench.yaml"))
    t1, c1 = time.perf_counter(), time.process_time()
    report = verify(d, points=2)
    t2, c2 = time.perf_counter(), time.process_time()
    slow = max(report.checks, key=lambda c: c.seconds)
    print(json.dumps({"design": t1 - t0, "wall": t2 - t1, "cpu": c2 - c1, "ok": report.ok,
                      "slowest": f"{slow.name} {slow.seconds:.1f} s"}))


def run(case: str, tree, cap: float) -> dict | None:
    """One case in a fresh interpreter for ``tree`` (None: this checkout); None past the cap."""
    env = dict(os.environ, PYTHONHASHSEED="0", PYTHONPATH=str(tree or ROOT))
    with tempfile.TemporaryDirectory() as d:      # not this checkout as the working directory
        try:
            proc = subprocess.run([sys.executable, str(Path(__file__).resolve()), "--worker",
                                   case], capture_output=True, text=True, env=env, cwd=d,
                                  timeout=cap)
        except subprocess.TimeoutExpired:
            return None
    if proc.returncode != 0:
        raise RuntimeError(f"{case} ({tree or 'this tree'}) failed:\n{proc.stderr}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def cell(r) -> str:
    if r is None:
        return "> cap"
    return f"{r['wall']:.1f} ({r['cpu']:.1f} CPU){'' if r['ok'] else ' NOT proven'}"


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--tree", type=Path, help="another lyapgen checkout: the 'before' column")
    ap.add_argument("--case", nargs="+", choices=list(CASES), default=list(CASES))
    ap.add_argument("--cap", type=float, default=300.0, help="seconds per case and tree")
    ap.add_argument("--worker", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        worker(args.worker)
        return
    trees = ([args.tree] if args.tree else []) + [None]
    head = ["case", "design s"] + [f"verify s, {t}" for t in trees if t] + \
        ["verify s, this tree", "slowest check (this tree)"]
    print("| " + " | ".join(head) + " |")
    print("|---" * len(head) + "|")
    for case in args.case:
        rs = [run(case, t, args.cap) for t in trees]
        mine = rs[-1]
        design = f"{mine['design']:.1f}" if mine else "—"
        print(f"| {case} | {design} | " + " | ".join(cell(r) for r in rs) +
              f" | {mine['slowest'] if mine else '—'} |", flush=True)
    print(f"\nverify(design, points=2) wall seconds (CPU seconds of that process); cap "
          f"{args.cap:g} s per run; {os.cpu_count()} CPUs.")


if __name__ == "__main__":
    main()
