"""The Python front door: plant file -> design -> proof -> code -> simulation.

Every function here is re-exported by :mod:`lyapgen`, so a session reads::

    >>> import lyapgen
    >>> d = lyapgen.design("examples/chain3.yaml")
    >>> lyapgen.verify(d).passed
    True

Importing :mod:`lyapgen` is cheap: SymPy, NumPy and the design machinery load on
the first call that needs them.
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from typing import TYPE_CHECKING, Mapping, Optional, Sequence, Union

if TYPE_CHECKING:  # pragma: no cover - typing only
    import numpy as np

    from .codegen import GenerateResult
    from .design.result import Design
    from .plant.model import Plant
    from .sim.run import Run
    from .verify import ProofReport

__all__ = ["load_plant", "plant_from_text", "design", "verify", "generate", "simulate",
           "to_control", "Simulation"]

PathLike = Union[str, "os.PathLike[str]"]


def load_plant(path: PathLike) -> "Plant":
    """Read and validate a plant file.

    Parameters
    ----------
    path : str or path-like
        The YAML plant file (see the README for its format).

    Returns
    -------
    Plant
        The validated plant: states, inputs, parameters, dynamics, the design and
        simulation blocks.

    Raises
    ------
    PlantError
        The file cannot be read or is not a valid plant file; the message names
        the file, the line and the key.

    Examples
    --------
    >>> import lyapgen
    >>> plant = lyapgen.load_plant("examples/chain3.yaml")
    >>> plant.name, plant.method
    ('chain3', 'tuning_functions')
    >>> [s.name for s in plant.states]
    ['x1', 'x2', 'x3']
    """
    from .plant.loader import load_plant as _load
    return _load(path)


def plant_from_text(text: str, file: str = "<text>") -> "Plant":
    """Validate a plant given as YAML text.

    Parameters
    ----------
    text : str
        The plant file's contents.
    file : str, optional
        The name error messages give for the text (default ``"<text>"``).

    Returns
    -------
    Plant

    Raises
    ------
    PlantError
        As :func:`load_plant`, with lines counted in ``text``.

    Examples
    --------
    >>> import lyapgen
    >>> plant = lyapgen.plant_from_text('''
    ... name: integrator
    ... states: [x]
    ... inputs: [u]
    ... dynamics: {x: u}
    ... design: {method: lqr, Q: [1], R: 1}
    ... ''')
    >>> plant.name, plant.method
    ('integrator', 'lqr')
    >>> lyapgen.plant_from_text("name: bad\\nstates: [x]\\n")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    lyapgen.errors.PlantError: <text>...
    """
    from .plant.loader import plant_from_text as _from_text
    return _from_text(text, file)


def _as_plant(plant) -> "Plant":
    from .plant.model import Plant
    if isinstance(plant, Plant):
        return plant
    if isinstance(plant, (str, os.PathLike)):
        return load_plant(plant)
    raise TypeError(f"expected a Plant or the path of a plant file, got {type(plant).__name__}")


def _as_design(obj) -> "Design":
    from .design.result import Design
    return obj if isinstance(obj, Design) else design(obj)


def design(plant: Union["Plant", PathLike], options=None) -> "Design":
    """Derive the controller, its Lyapunov function and its claim about V'.

    Parameters
    ----------
    plant : Plant or str or path-like
        A plant from :func:`load_plant` / :func:`plant_from_text`, or the path of
        a plant file. The method is the file's ``design.method``.
    options : DesignOptions, optional
        The typed ``design:`` options (:mod:`lyapgen.plant.options`); default the
        plant's own (``plant.options``).

    Returns
    -------
    Design
        The law ``control``, the update laws ``xi_dot``, ``lyapunov`` (V), the
        ``claim`` and the ``gains``; printed in a REPL it shows the method, the
        claim and the gains.

    Raises
    ------
    PlantError
        Bad input, or the plant does not have the structure the method needs
        (the message names the term that breaks it).

    Examples
    --------
    >>> import lyapgen
    >>> d = lyapgen.design("examples/chain3.yaml")
    >>> d.method, [s.name for s in d.controller_states]
    ('tuning_functions', ['theta_hat'])
    >>> d
    <Design chain3: tuning_functions, 3 states, 1 input, 3 steps
      xi: theta_hat
      r: yr, yr_d1, yr_d2, yr_d3
      claim: V' = -Σ c_i z_i²
      gains: c1=2, c2=2, c3=2, gamma=1>
    """
    from .design import design as _design
    return _design(_as_plant(plant), options)


def verify(design: "Design", *, points: int = 4, seed: int = 0) -> "ProofReport":
    """Prove the design's claim about V' along the closed loop.

    Two independent arguments: an exact symbolic identity and a randomised
    identity test (exact modular arithmetic for rational laws).

    Parameters
    ----------
    design : Design or Plant or path
        What :func:`design` returned (a plant or a path is designed first).
    points : int, optional
        Random points of the randomised identity test (default 4).
    seed : int, optional
        Seed of those points (default 0).

    Returns
    -------
    ProofReport
        ``.ok`` (alias ``.passed``: no check failed), ``.verdict()`` and ``.checks``, one
        entry per argument, each with ``name``, ``status`` (passed, failed, skipped or
        assumed), ``kind`` and ``detail``; ``.lines()`` prints them.

    Examples
    --------
    >>> import lyapgen
    >>> proof = lyapgen.verify(lyapgen.design("examples/chain3.yaml"))
    >>> proof.passed
    True
    >>> [c.kind for c in proof.checks]
    ['exact symbolic', 'randomised exact identity test']
    """
    from .verify import verify as _verify
    return _verify(_as_design(design), points=points, seed=seed)


def generate(design: "Design", outdir: PathLike = "generated", target: str = "all", *,
             check: bool = False) -> "GenerateResult":
    """Write the generated controller: ``<name>.py`` (NumPy) and ``<name>.c``/``.h``.

    Files are rendered in memory first and each is replaced atomically only if
    its bytes change; on an error nothing is written.

    Parameters
    ----------
    design : Design or Plant or path
        What :func:`design` returned.
    outdir : str or path-like, optional
        Output directory (default ``"generated"``), created if missing.
    target : {"all", "numpy", "c"}, optional
        Which files to emit.
    check : bool, optional
        Write nothing; ``.changed`` lists the files that would change.

    Returns
    -------
    GenerateResult
        ``.files`` (paths), ``.changed`` (names whose bytes differ), ``.sizes``.

    Examples
    --------
    >>> import lyapgen, tempfile
    >>> d = lyapgen.design("examples/chain3.yaml")
    >>> out = lyapgen.generate(d, tempfile.mkdtemp())
    >>> sorted(p.name for p in out.files)
    ['chain3.c', 'chain3.h', 'chain3.py']
    """
    from .codegen import generate as _generate
    return _generate(_as_design(design), outdir, target=target, check=check)


@dataclass
class Simulation:
    """One closed-loop run of the generated controller against the true plant.

    Attributes
    ----------
    t : ndarray, shape (T,)
    x : ndarray, shape (T, n)
        States, in ``STATES`` order.
    xi : ndarray, shape (T, m)
        Controller states ξ.
    u : ndarray, shape (T, k)
        Control inputs.
    r : ndarray, shape (T, len(REFERENCE))
        The reference and its derivatives.
    V : ndarray, shape (T,)
        The Lyapunov function along the run (with the true parameters).
    checks : list
        The claim and performance checks, each with ``name``, ``passed`` and ``figure``.
    run : Run
        The harness's own record (solver statistics, error signal).
    """

    t: "np.ndarray"
    x: "np.ndarray"
    xi: "np.ndarray"
    u: "np.ndarray"
    r: "np.ndarray"
    V: "np.ndarray"
    checks: list
    run: "Run"

    @property
    def passed(self) -> bool:
        """True when every check passed."""
        return all(c.passed for c in self.checks)

    def lines(self) -> list:
        """The checks as printed by ``lyapgen simulate``."""
        return [c.line() for c in self.checks]

    def plot(self, path: PathLike):
        """Write the figure of ``lyapgen simulate --plot`` (PNG); returns its path."""
        from .sim.output import plot
        return plot(self.run, path)

    def to_csv(self, path: PathLike):
        """Write the trajectory, one column per signal; returns its path."""
        from .sim.output import write_csv
        return write_csv(self.run, path)

    def __repr__(self) -> str:
        s = self.run.setup
        state = "passed" if self.passed else "FAILED: " + ", ".join(
            c.name for c in self.checks if not c.passed)
        return (f"<Simulation {s.design.plant.name}: t = 0..{self.t[-1]:g}, {self.t.size} samples,"
                f" {self.run.solution.method}; checks {state}>")


def simulate(design: "Design", controller: str = "numpy", *,
             x0: Optional[Sequence[float]] = None,
             parameters: Optional[Mapping[str, float]] = None,
             xi0: Optional[Sequence[float]] = None, samples: Optional[int] = None) -> Simulation:
    """Run the generated controller in closed loop with the true plant.

    The controller is generated afresh (NumPy module or compiled C) and
    integrated with the plant model of the file's ``simulation`` block.

    Parameters
    ----------
    design : Design or Plant or path
        What :func:`design` returned; its plant file needs a ``simulation`` block.
    controller : {"numpy", "c"}, optional
        Which generated controller to run (``"c"`` needs a C compiler).
    x0 : sequence of float, optional
        Initial state (default: ``simulation.x0``).
    parameters : mapping, optional
        True values of unknown parameters by name (default: ``simulation.parameters``).
    xi0 : sequence of float, optional
        Initial controller state (default: ``simulation.xi0`` or ``XI0``).
    samples : int, optional
        Output grid size (default 2001 points over ``[0, t_final]``).

    Returns
    -------
    Simulation
        ``t``, ``x``, ``xi``, ``u``, ``r``, ``V``, ``checks`` and ``passed``;
        ``plot(path)`` and ``to_csv(path)`` write the figure and the table.

    Raises
    ------
    PlantError
        No simulation block, or values that do not fit the design.

    Examples
    --------
    >>> import lyapgen
    >>> run = lyapgen.simulate(lyapgen.design("examples/chain3.yaml"))
    >>> run.passed, run.x.shape, run.u.shape
    (True, (2001, 3), (2001, 1))
    >>> bool(run.V[-1] < 1e-3 * run.V[0])
    True
    >>> [c.name for c in run.checks][:3]
    ['integration', 'finite and bounded', 'V non-increasing']
    """
    import numpy as np

    from .sim import checks, make_setup
    from .sim import simulate as _simulate

    d = _as_design(design)
    setup = make_setup(d, controller)
    theta = None
    if parameters is not None:
        unknown = sorted(set(parameters) - set(setup.parameter_names))
        if unknown:
            raise ValueError(f"unknown parameter(s) {', '.join(unknown)}; the plant's unknown "
                             f"parameters: {', '.join(setup.parameter_names) or 'none'}")
        theta = setup.theta.copy()
        for k, v in parameters.items():
            theta[setup.parameter_names.index(k)] = float(v)
    run = _simulate(setup, None if x0 is None else np.asarray(x0, float)[None, :], theta,
                    xi0=None if xi0 is None else np.asarray(xi0, float), samples=samples)
    return Simulation(run.t, run.x[0], run.xi[0], run.u[0], run.r, run.V[0], checks(run), run)


def to_control(design: "Design", *, reference: str = "internal", controller: str = "numpy"):
    """The plant and the generated controller as python-control ``NonlinearIOSystem`` s.

    Parameters
    ----------
    design : Design or Plant or path
        What :func:`design` returned.
    reference : {"internal", "input"}, optional
        ``"internal"``: the controller computes r and its derivatives from
        ``simulation.reference``; ``"input"``: they are inputs of the controller
        block, named as ``REFERENCE``.
    controller : {"numpy", "c"}, optional
        Which generated controller runs inside the block.

    Returns
    -------
    plant_sys, controller_sys : control.NonlinearIOSystem
        Ready for ``ct.interconnect`` (signal names match) and
        ``ct.input_output_response``; the plant's ``params`` are the true
        parameters, the controller's the gains. Details:
        :func:`lyapgen.pycontrol.to_control`.

    Raises
    ------
    ModuleNotFoundError
        python-control is not installed; the message says
        ``pip install 'lyapgen[control]'``.

    Examples
    --------
    >>> import lyapgen
    >>> plant_sys, controller_sys = lyapgen.to_control("examples/chain3.yaml")
    >>> plant_sys.state_labels, plant_sys.params
    (['x1', 'x2', 'x3'], {'theta': 0.7})
    >>> controller_sys.input_labels, controller_sys.output_labels
    (['x1', 'x2', 'x3'], ['u'])
    """
    from .pycontrol import to_control as _to_control
    return _to_control(_as_design(design), reference=reference, controller=controller)
