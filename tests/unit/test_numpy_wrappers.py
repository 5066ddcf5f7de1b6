"""NumPy control / xi_dot as thin wrappers over closed_loop (render.numpy_layout)."""
from __future__ import annotations

import importlib

import numpy as np
import pytest

from lyapgen.codegen import build_ir, load_module
from lyapgen.design import design
from tests.helpers import chain_plant

RENDER = importlib.import_module("lyapgen.codegen.render")
BOTH = frozenset(("control", "xi_dot"))


def _module(ir, tmp_path, layout):
    path = tmp_path / layout / f"{ir.name}.py"
    path.parent.mkdir()
    path.write_text(RENDER.render_numpy(ir, layout=layout))
    return load_module(path), path.read_text()


def _states(ir, rng, shape):
    return [rng.uniform(-0.4, 0.4, shape + (len(names),))
            for names in (ir.states, ir.controller_states, ir.reference)]


def _same(a, b):
    """The same result as the body of its own gives: shape, dtype, C-contiguous, the values
    (to rounding: the functions' IRs may group a sum otherwise)."""
    assert isinstance(a, np.ndarray) and a.shape == b.shape and a.dtype == b.dtype == float
    assert a.flags.c_contiguous
    np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-13)


def _compare(ir, wrapped, separate, rng):
    m = len(ir.inputs)
    for shape in [(), (3,), (37,), (2, 5)]:         # scalar, the small path, a batch, (2, 5)
        args = _states(ir, rng, shape)
        for name in ("control", "xi_dot"):
            _same(getattr(wrapped, name)(*args), getattr(separate, name)(*args))
        u, xd = wrapped.closed_loop(*args)
        _same(np.ascontiguousarray(u), separate.control(*args))
        assert u.shape == shape + (m,) and xd.shape == shape + (len(ir.controller_states),)
    # broadcasting: one xi and r for a batch of x
    x, xi, r = _states(ir, rng, (6,))
    for name in ("control", "xi_dot"):
        _same(getattr(wrapped, name)(x, xi[0], r[0]), getattr(separate, name)(x, xi[0], r[0]))
    if ir.gains:
        g = {ir.gains[0][0]: ir.gains[0][1] * 1.5 + 0.25}
        for name in ("control", "xi_dot"):
            _same(getattr(wrapped, name)(x, xi, r, gains=g),
                  getattr(separate, name)(x, xi, r, gains=g))
            _same(getattr(wrapped, name)(x[0], xi[0], r[0], g),
                  getattr(separate, name)(x[0], xi[0], r[0], g))
        with pytest.raises(KeyError, match="unknown gain"):
            wrapped.control(x, xi, r, gains={"no_such_gain": 1.0})
    with pytest.raises(ValueError, match="x must have shape"):
        wrapped.control(x[:, :-1], xi, r)


def test_large_law_is_wrapped_and_equals_the_separate_bodies(tmp_path):
    """chain n = 6 (closed_loop 4773 operations) is past the threshold: control calls
    closed_loop (which has its operations), xi_dot does not (closed_loop has 1.2x its
    operations); forced, xi_dot does too. The law is printed once, and each wrapper gives
    what its own body gives (scalar, small and large batches, broadcast, gains)."""
    ir = build_ir(design(chain_plant(6)))
    cl, xi_dot = ir.closed_loop, ir.function("xi_dot")
    assert cl.ops >= RENDER.NUMPY_SHARED_OPS and cl.ops > RENDER.NUMPY_SHARED * xi_dot.ops
    assert RENDER.numpy_layout(ir) == {"control"}
    separate, old = _module(ir, tmp_path, "separate")
    assert "def _control_kernel(" in old and "def _xi_dot_kernel(" in old
    auto, text = _module(ir, tmp_path, "auto")
    assert "def _control_kernel(" not in text and "def _control_point(" not in text
    assert "return np.ascontiguousarray(closed_loop(x, xi, r, gains)[0])" in text
    assert "def _xi_dot_kernel(" in text
    assert len(text) < 0.75 * len(old)
    _compare(ir, auto, separate, np.random.default_rng(11))
    shared, text = _module(ir, tmp_path, "shared")
    assert "def _control_kernel(" not in text and "def _xi_dot_kernel(" not in text
    assert "return np.ascontiguousarray(closed_loop(x, xi, r, gains)[1])" in text
    assert len(text) < 0.5 * len(old)
    _compare(ir, shared, separate, np.random.default_rng(12))
    with pytest.raises(ValueError, match="layout"):
        RENDER.render_numpy(ir, layout="inline")


@pytest.mark.parametrize("name, expect", [
    ("arm2", BOTH),                              # two inputs; 1.12x, 1.12x
    ("chain3", frozenset(("control",))),         # xi_dot costs 1.56x in closed_loop
    ("backstepping3", frozenset(("control",))),  # a static law: no xi_dot to wrap
])
def test_small_laws_wrapped_on_request(name, expect, example_design, tmp_path, monkeypatch):
    """Below the threshold nothing is wrapped (the bundled examples keep their bytes, which
    the golden test checks); with the threshold at 0 the ratio rule decides, and each
    wrapper gives what its own body gives."""
    ir = build_ir(example_design(name))
    assert RENDER.numpy_layout(ir) == frozenset()
    separate, _ = _module(ir, tmp_path, "separate")
    monkeypatch.setattr(RENDER, "NUMPY_SHARED_OPS", 0)
    assert RENDER.numpy_layout(ir) == expect
    wrapped, text = _module(ir, tmp_path, "auto")
    assert ("def _xi_dot_kernel(" in text) == ("xi_dot" not in expect)
    _compare(ir, wrapped, separate, np.random.default_rng(13))


def test_layout_rule(example_design, monkeypatch):
    """numpy_layout: closed_loop's operations at least NUMPY_SHARED_OPS, and at most
    NUMPY_SHARED times the wrapped function's."""
    ir = build_ir(example_design("chain3"))
    cl, control, xi_dot = ir.closed_loop, ir.function("control"), ir.function("xi_dot")
    monkeypatch.setattr(RENDER, "NUMPY_SHARED_OPS", cl.ops + 1)
    assert RENDER.numpy_layout(ir) == frozenset()
    monkeypatch.setattr(RENDER, "NUMPY_SHARED_OPS", cl.ops)
    assert RENDER.numpy_layout(ir) == {"control"}
    monkeypatch.setattr(RENDER, "NUMPY_SHARED", cl.ops / xi_dot.ops)
    assert RENDER.numpy_layout(ir) == BOTH
    monkeypatch.setattr(RENDER, "NUMPY_SHARED", 0.99 * cl.ops / control.ops)
    assert RENDER.numpy_layout(ir) == frozenset()
