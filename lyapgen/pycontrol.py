"""A design as python-control blocks: the true plant and the generated controller.

python-control is an optional dependency (``pip install 'lyapgen[control]'``).
"""
from __future__ import annotations

import numpy as np

__all__ = ["to_control"]

INSTALL = "pip install 'lyapgen[control]'  (or: pip install 'control>=0.10')"


def _import_control():
    try:
        import control
    except ModuleNotFoundError as exc:
        if exc.name != "control":
            raise
        raise ModuleNotFoundError(
            f"lyapgen.to_control needs python-control, which is not installed; install it with: "
            f"{INSTALL}", name="control") from None
    return control


def to_control(design, *, reference: str = "internal", controller: str = "numpy"):
    """Return ``(plant_sys, controller_sys)``, two python-control ``NonlinearIOSystem`` s.

    ``plant_sys``
        x' = f(x, u, θ, t): the plant model with the simulation block's
        disturbance (if any). States and outputs are ``STATES``, inputs ``INPUTS``;
        ``params`` holds the true values of the unknown parameters (from
        ``simulation.parameters``, else their nominal values), so
        ``params={"theta": 0.9}`` in ``input_output_response`` changes them.
    ``controller_sys``
        The generated controller: its state is ξ (``CONTROLLER_STATES``), its
        outputs are ``INPUTS``, its inputs are ``STATES`` and, with
        ``reference="input"``, the ``REFERENCE`` entries (the reference and its
        derivatives). With ``reference="internal"`` (default) the controller
        computes them from ``simulation.reference``. ``params`` are the gains
        (``GAINS``, defaults as generated).

    Signal names match, so ``ct.interconnect([plant_sys, controller_sys],
    inputs=[], outputs=...)`` closes the loop; the closed loop's state is
    ``(x, ξ)`` in that order (``x0`` then ``XI0``).

    Parameters
    ----------
    design : Design
        What :func:`lyapgen.design` returned.
    reference : {"internal", "input"}, optional
        Where the controller gets r from (see above).
    controller : {"numpy", "c"}, optional
        Which generated controller runs inside the block.

    Returns
    -------
    tuple of control.NonlinearIOSystem

    Raises
    ------
    ModuleNotFoundError
        python-control is not installed (the message gives the install command).

    Examples
    --------
    >>> import control as ct, numpy as np, lyapgen
    >>> d = lyapgen.design("examples/chain3.yaml")
    >>> plant, ctrl = lyapgen.to_control(d)
    >>> plant.input_labels, ctrl.state_labels
    (['u'], ['theta_hat'])
    >>> loop = ct.interconnect([plant, ctrl], inputs=[], outputs=["x1", "u"])
    >>> t = np.linspace(0, 20, 201)
    >>> resp = ct.input_output_response(loop, t, 0, X0=[0.5, 0, 0, 0.0],
    ...                                 solve_ivp_method="DOP853",
    ...                                 solve_ivp_kwargs=dict(rtol=1e-8, atol=1e-10))
    >>> bool(abs(resp.outputs[0, -1] - np.sin(20)) < 1e-3)    # x1 tracks sin t
    True
    """
    if reference not in ("internal", "input"):
        raise ValueError(f"reference must be 'internal' or 'input', got {reference!r}")
    ct = _import_control()
    from .sim.core import References, TruePlant, generate_controller

    name = design.plant.name
    states = [s.name for s in design.states]
    inputs = [s.name for s in design.inputs]
    params = [s.name for s in design.parameters]
    spec = design.plant.simulation
    true = {s.name: float(v) for s, v in spec.parameters.items()} if spec is not None else {}
    nominal = {p.name: float(p.nominal) for p in design.plant.unknown_parameters}
    plant_params = {p: true.get(p, nominal.get(p, 0.0)) for p in params}
    model = TruePlant(design)

    def plant_update(t, x, u, prm):
        theta = np.array([[float(prm[p]) for p in params]]).reshape(1, len(params))
        return model(np.asarray(x, float).reshape(1, -1), np.asarray(u, float).reshape(1, -1),
                     theta, np.array([float(t)]))[0]

    plant_sys = ct.nlsys(plant_update, lambda t, x, u, prm: x, inputs=inputs, outputs=states,
                         states=states, params=plant_params, name=f"{name}_plant")

    ctl = generate_controller(design, controller)
    mod = ctl.module
    n, m, nr = len(states), len(mod.CONTROLLER_STATES), len(mod.REFERENCE)
    gains = dict(mod.GAINS)
    refs = References(design) if reference == "internal" else None

    def split(t, u):
        u = np.asarray(u, float).reshape(-1)
        x = u[:n]
        if refs is None:
            r = u[n:n + nr]
        else:
            r = refs(np.array([float(t)]))[0] if nr else np.zeros(0)
        return x, r

    def own(prm):
        return {k: v for k, v in prm.items() if k in gains} if prm else None

    # u and xi' from closed_loop, the evaluation lyapgen.simulate integrates (equal to
    # control and xi_dot to rounding), so this loop and simulate's agree to the last bit
    def ctl_update(t, xi, u, prm):
        x, r = split(t, u)
        return np.asarray(ctl.closed_loop(x, np.asarray(xi, float).reshape(m), r, own(prm))[1],
                          float).reshape(m)

    def ctl_output(t, xi, u, prm):
        x, r = split(t, u)
        return np.asarray(ctl.closed_loop(x, np.asarray(xi, float).reshape(m), r, own(prm))[0],
                          float).reshape(len(inputs))

    ctl_inputs = states + (list(mod.REFERENCE) if refs is None else [])
    controller_sys = ct.nlsys(ctl_update if m else None, ctl_output, inputs=ctl_inputs,
                              outputs=inputs,
                              states=list(mod.CONTROLLER_STATES) if m else None,
                              params=gains, name=f"{name}_controller")
    controller_sys.lyapgen_controller = ctl     # keeps a loaded C library alive
    return plant_sys, controller_sys
