"""Typed design options: what a design method reads from ``design:`` (docs/plant-file.md §2).

The loader (:mod:`lyapgen.plant.design_options`) builds one frozen options object
per plant, of the class the method table names (:mod:`lyapgen.plant.methods`);
a design function receives it as ``design(plant, options)`` and never sees YAML.

Every option block remembers where it was written (:class:`Origin`), so a design
can refuse a value with an error located at its key and line::

    q = options.Q                      # a Numbers block, or None if not given
    raise q.error("Q must be positive definite")          # at design.Q
    raise q.error("pole 3 is not negative", "[2]")        # at design.Q[2]

Absent optional blocks are ``None`` (``Q``, ``clf``, ``damping`` ...), or a
default instance whose ``given`` is False (``gains``, ``cancellation``,
``adaptation``).
"""
from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Mapping, Optional

import sympy as sp

from ..errors import DesignError, Problem


# -- where an option came from ----------------------------------------------------------------
@dataclass(frozen=True)
class Origin:
    """The file, dotted key and lines of one option block (``design.reference_model``).

    ``lines`` maps the full dotted path of the block and of everything inside it
    (``design.reference_model.poles[1]``) to its line; it is empty for a block the
    file does not give (a default), whose errors then carry the ``design:`` line.
    """

    file: Optional[str]
    key: str
    lines: Mapping[str, int] = field(default_factory=dict, compare=False, repr=False)
    fallback_line: Optional[int] = field(default=None, compare=False, repr=False)

    def path(self, sub: str = "") -> str:
        """The dotted path of ``sub`` inside this block (``"poles"``, ``"[2]"``, ``"poles[1]"``)."""
        if not sub:
            return self.key
        return self.key + sub if sub.startswith("[") else f"{self.key}.{sub}"

    def line(self, sub: str = "") -> Optional[int]:
        path = self.path(sub)
        if path in self.lines:
            return self.lines[path]
        return self.lines.get(self.key, self.fallback_line)

    def error(self, message: str, sub: str = "") -> DesignError:
        """A DesignError at ``sub`` inside this block (its own key when ``sub`` is "")."""
        return DesignError(Problem(self.file, self.path(sub), self.line(sub), message))


@dataclass(frozen=True)
class Option:
    """Base of every option block: its :class:`Origin` and located errors."""

    origin: Origin = field(default=Origin(None, "design"), kw_only=True, compare=False,
                           repr=False)

    @property
    def given(self) -> bool:
        """True if the plant file wrote this block (False for a default)."""
        return self.origin.key in self.origin.lines

    @property
    def key(self) -> str:
        return self.origin.key

    def error(self, message: str, sub: str = "") -> DesignError:
        return self.origin.error(message, sub)


# -- value blocks ------------------------------------------------------------------------------
@dataclass(frozen=True)
class Numbers(Option):
    """A number, a list of numbers or a list of rows: a gain, ``Q``, ``R``.

    ``form`` is ``"scalar"`` (``value`` a number), ``"list"`` (a tuple of numbers)
    or ``"rows"`` (a tuple of equally long tuples; squareness is not implied).
    Every entry is an exact real number; signs and shapes are checked by the
    reader of the key (gains: entries or diagonal > 0) and by the design (sizes).
    """

    form: str
    value: object


@dataclass(frozen=True)
class Gains(Option):
    """``design.gains``: the gains the file gives, by name (absent names take defaults)."""

    values: tuple = ()          # ((name, Numbers), ...) in file order

    def get(self, name: str) -> Optional[Numbers]:
        for n, v in self.values:
            if n == name:
                return v
        return None

    def __contains__(self, name: str) -> bool:
        return self.get(name) is not None


@dataclass(frozen=True)
class Cancellation(Option):
    """``design.cancellation``: ``full`` (default) or ``selective`` (eq. 144–146)."""

    mode: str = "full"


@dataclass(frozen=True)
class Expression(Option):
    """One expression key (``clf``, ``inertia``, ``force``, ``weighting``).

    ``expr`` uses the states and the parameters the key allows, with the known
    parameters replaced by their values.
    """

    expr: sp.Expr


@dataclass(frozen=True)
class ReferenceModel(Option):
    """``design.reference_model``: exactly one of ``poles`` / ``coefficients``; ``gain``;
    or the matrices ``A`` (n×n, Hurwitz) and ``B`` (n×k) of x_m' = A x_m + B r."""

    poles: Optional[tuple] = None
    coefficients: Optional[tuple] = None     # (a_m1, ..., a_mn)
    gain: Optional[sp.Expr] = None           # g_m; None: a_m1 (unit steady-state gain)
    A: Optional[tuple] = None                # multi-input form {A: A_m, B: B_m}: rows
    B: Optional[tuple] = None


@dataclass(frozen=True)
class Uncertainty(Option):
    """``design.uncertainty``: ``adaptive`` or ``{bound, mode, epsilon}``."""

    kind: str                                # "adaptive" | "robust"
    mode: Optional[str] = None               # "sign" | "saturation" (robust)
    epsilon: Optional[sp.Expr] = None        # > 0 (saturation)
    bound: Optional[sp.Expr] = None          # Δ(x) in the states and known parameters


@dataclass(frozen=True)
class Nominal(Option):
    """``design.nominal``: the nominal law u0(x) and its Lyapunov function V0(x).

    ``control`` is one expression, or a tuple of them when the file gave a list (one per
    input); :meth:`controls` checks the count against the plant's inputs."""

    control: object
    lyapunov: sp.Expr

    def controls(self, m: int) -> tuple:
        """u0 as one expression per input (m of them), or a DesignError at ``control``."""
        u0 = self.control if isinstance(self.control, tuple) else (self.control,)
        if len(u0) != m:
            got = f"a list of {len(u0)}" if isinstance(self.control, tuple) else "one expression"
            raise self.error(f"nominal.control needs one u0_j(x) per input ({m}), got {got}",
                             "control")
        return u0


@dataclass(frozen=True)
class Setpoint(Option):
    """``design.setpoint``: one constant per coordinate (robot_pd)."""

    values: tuple


MODIFICATIONS = ("none", "sigma", "e1", "projection")


@dataclass(frozen=True)
class Adaptation(Option):
    """``design.adaptation``: the robust modification of the update laws (docs/plant-file.md §2).

    ``modification`` is ``none`` (default), ``sigma`` (with ``sigma`` > 0), ``e1``
    (with ``nu`` > 0, and optionally ``epsilon`` > 0: the smooth leakage ν√(|e|² + ε²) of
    the strict-feedback chains) or ``projection`` (every unknown parameter has ``bounds``).
    """

    modification: str = "none"
    sigma: Optional[sp.Expr] = None
    nu: Optional[sp.Expr] = None
    epsilon: Optional[sp.Expr] = None

    @property
    def is_default(self) -> bool:
        return self.modification == "none"


@dataclass(frozen=True)
class Damping(Option):
    """``design.damping``: nonlinear damping κ_i > 0, one per step (a scalar: all equal)."""

    values: tuple
    uniform: bool                            # written as a scalar


@dataclass(frozen=True)
class Weights(Option):
    """``design.weights``: κ_2..κ_n > 0 in V_i = κ_i V_(i−1) + z_i²/2 (eq. 149).

    ``values`` the flat list (one chain, or one κ per block after the first); ``per_chain``
    (triangular chains) one tuple κ_2..κ_ρ per input's chain, in the order of ``inputs``."""

    values: tuple
    per_chain: Optional[tuple] = None


# -- the options of each method family ---------------------------------------------------------
@dataclass(frozen=True)
class DesignOptions:
    """The options every method takes: ``gains`` and ``cancellation``.

    Subclasses add one field per YAML key under ``design:``; the field name is the
    key (see :data:`lyapgen.plant.design_options.READERS`).
    """

    method: str
    origin: Origin = field(compare=False, repr=False)
    gains: Gains = Gains()
    cancellation: Cancellation = Cancellation()

    @classmethod
    def keys(cls) -> tuple:
        """The YAML keys allowed under ``design:`` for this options class."""
        skip = ("method", "origin")
        return ("method",) + tuple(f.name for f in fields(cls) if f.name not in skip)

    def error(self, key: str, message: str) -> DesignError:
        """A DesignError at ``design.<key>`` (its line if given, else the ``design:`` line)."""
        return self.origin.error(message, key)

    def refuse(self, *keys: str) -> None:
        """Refuse every option among ``keys`` that the file sets to a non-default value.

        A design calls this for the options it does not implement (yet), so that no
        key is silently ignored.
        """
        for key in keys:
            opt = getattr(self, key)
            if opt is None:
                continue
            what = _NOT_DEFAULT.get(key)
            text = what(opt) if what else (key if opt.given else None)
            if text:
                raise opt.error(f"{text} is not available for method {self.method} in this "
                                "version")


_NOT_DEFAULT = {
    "adaptation": lambda o: None if o.is_default else f"modification '{o.modification}'",
    "cancellation": lambda o: None if o.mode == "full" else f"cancellation '{o.mode}'",
    "damping": lambda o: "nonlinear damping",
    "weights": lambda o: "weights (eq. 149)",
}


@dataclass(frozen=True)
class BacksteppingOptions(DesignOptions):
    """``backstepping``: gains ``c``; ``damping``, ``weights``."""

    damping: Optional[Damping] = None
    weights: Optional[Weights] = None


@dataclass(frozen=True)
class AdaptiveBacksteppingOptions(BacksteppingOptions):
    """``adaptive_backstepping``, ``tuning_functions``: gains ``c``, ``gamma``; ``adaptation``."""

    adaptation: Adaptation = Adaptation()


@dataclass(frozen=True)
class LqrOptions(DesignOptions):
    """``lqr``: ``Q`` (⪰ 0) and ``R`` (≻ 0), default I."""

    Q: Optional[Numbers] = None
    R: Optional[Numbers] = None


@dataclass(frozen=True)
class SontagOptions(LqrOptions):
    """``sontag``: ``clf`` (omitted: xᵀPx from LQR on the linearisation with ``Q``, ``R``)."""

    clf: Optional[Expression] = None


@dataclass(frozen=True)
class MracOptions(DesignOptions):
    """``mrac``: ``reference_model`` (required), ``Q``, gain ``gamma``, ``adaptation``."""

    reference_model: Optional[ReferenceModel] = None
    Q: Optional[Numbers] = None
    adaptation: Adaptation = Adaptation()


@dataclass(frozen=True)
class RedesignOptions(LqrOptions):
    """``lyapunov_redesign``: ``uncertainty`` (required), ``nominal``, ``Q``, ``R``,
    ``adaptation``."""

    uncertainty: Optional[Uncertainty] = None
    nominal: Optional[Nominal] = None
    adaptation: Adaptation = Adaptation()


@dataclass(frozen=True)
class RobotPdOptions(DesignOptions):
    """``robot_pd``: gains ``Kp``, ``Kd`` (and ``Kz`` with actuators); ``setpoint``."""

    setpoint: Optional[Setpoint] = None


@dataclass(frozen=True)
class RobotTrackingOptions(DesignOptions):
    """``robot_tracking``: gains ``Lambda``, ``K`` (and ``Kz`` with actuators)."""


@dataclass(frozen=True)
class RobotAdaptiveOptions(DesignOptions):
    """``robot_adaptive``: gains ``Lambda``, ``K``, ``gamma`` (and ``Kz`` with actuators);
    ``adaptation``."""

    adaptation: Adaptation = Adaptation()


@dataclass(frozen=True)
class StructuredOptions(DesignOptions):
    """``structured_adaptive`` (eq. 150–158).

    Gains ``c``, ``gamma``; keys ``weights`` and ``adaptation``.
    """

    weights: Optional[Weights] = None
    adaptation: Adaptation = Adaptation()


@dataclass(frozen=True)
class IntegralOptions(DesignOptions):
    """``integral_adaptive``: ``inertia``, ``force``, ``weighting``; ``adaptation``."""

    inertia: Optional[Expression] = None
    force: Optional[Expression] = None
    weighting: Optional[Expression] = None
    adaptation: Adaptation = Adaptation()
