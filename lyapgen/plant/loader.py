"""Read and validate a plant file (docs/plant-file.md §1)."""
from __future__ import annotations

import difflib
import hashlib
import keyword
import re
import sys
from pathlib import Path

import sympy as sp

from ..errors import PlantError, Problem
from .design_options import Context, read_options, subtree_lines
from .expr import RESERVED
from .methods import METHODS
from .model import Actuator, Parameter, Plant, SimulationSpec
from .read import expression, number
from .yamlsrc import MAX_BYTES, YNode, describe, load_yaml

TOP_KEYS = ("name", "description", "states", "inputs", "parameters", "dynamics", "output",
            "design", "simulation", "coordinates", "kinetic_energy", "potential_energy",
            "inertia_matrix", "actuators")
# actuators.<coordinate>: the motor that drives it (docs/plant-file.md §1)
ACTUATOR_KEYS = ("current", "inductance", "resistance", "torque_constant")
SIM_KEYS = ("parameters", "x0", "xi0", "t_final", "reference", "disturbance", "checks")
# simulation.checks: performance limits (docs/plant-file.md §1); each optional
CHECK_KEYS = ("settle_band", "settle_by", "final_error", "max_control")
PARAM_KEYS = ("unknown", "nominal", "sign", "bounds", "value")

C_KEYWORDS = {
    "auto", "break", "case", "char", "const", "continue", "default", "do", "double", "else",
    "enum", "extern", "float", "for", "goto", "if", "inline", "int", "long", "register",
    "restrict", "return", "short", "signed", "sizeof", "static", "struct", "switch", "typedef",
    "union", "unsigned", "void", "volatile", "while", "_Bool", "_Complex", "_Imaginary",
    "main", "size_t", "NULL", "abs", "fabs", "pow", "fmin", "fmax", "copysign", "hypot",
}
# Names the generated code uses for its own arguments and modules.
GENERATOR_NAMES = {"t", "np", "math"}
NAME_RE = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")
MAX_NAME = 64
MAX_T_FINAL = 10 ** 6
# A plant name becomes the module generated/<name>.py: it must not shadow a module that the
# generated code (or NumPy, which it imports) needs.
SHADOWED_MODULES = set(getattr(sys, "stdlib_module_names", ())) | {"numpy", "np", "lyapgen",
                                                                   "scipy", "sympy"}
YAML_WORDS = {True: "yes/no/on/off/true/false", False: "yes/no/on/off/true/false",
              None: "null/~ or nothing"}
MECHANICAL = tuple(m for m, row in METHODS.items() if row.kind == "mechanical")
# methods that track several outputs (`output: [x1, x3]`, docs/plant-file.md §7)
MULTI_OUTPUT = ("backstepping", "adaptive_backstepping", "tuning_functions", "mrac")
T_ONLY = "t may appear only in simulation.reference and simulation.disturbance"
HINT = "declare it under states, inputs or parameters"


def load_plant(path) -> Plant:
    """Read ``path`` and return a validated :class:`Plant`.

    Raises
    ------
    PlantError
        With one line per problem: file, line, YAML path and what is wrong.
    """
    path = Path(path)
    file = str(path)
    try:
        if path.is_dir():
            raise PlantError(Problem(file, "", None, "is a directory, not a plant file"))
        size = path.stat().st_size
        if size > MAX_BYTES:
            raise PlantError(Problem(file, "", None, f"the file is {size} bytes long; a plant "
                                     f"file may have at most {MAX_BYTES}"))
        data = path.read_bytes()
    except OSError as exc:
        raise PlantError(Problem(file, "", None,
                                 f"cannot read the plant file: {exc.strerror}")) from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise PlantError(Problem(file, "", None, "the plant file is not UTF-8 text")) from None
    root = load_yaml(text, file)
    return _Reader(root, file, hashlib.sha256(data).hexdigest()).plant()


def plant_from_text(text: str, file: str = "<text>") -> Plant:
    """Like :func:`load_plant` for YAML text (used by tests and the API)."""
    root = load_yaml(text, file)
    return _Reader(root, file, hashlib.sha256(text.encode()).hexdigest()).plant()


class _Reader:
    def __init__(self, root: YNode, file: str, sha: str):
        self.root, self.file, self.sha = root, file, sha
        self.declared: dict = {}          # name -> path where declared
        self.method, self.kind = None, None

    # -- basic values ----------------------------------------------------------
    def err(self, node: YNode, msg: str) -> PlantError:
        return node.error(msg)

    def name_list(self, node: YNode, what: str, allow_empty=False) -> list:
        items = node.require_seq(f"a list of {what} names")
        if not items and not allow_empty:
            raise self.err(node, f"no {what}s declared: the list is empty")
        names = []
        for item in items:
            names.append(self.identifier(item, what))
        return names

    def identifier(self, node: YNode, what: str) -> str:
        v = node.value
        if isinstance(v, bool) or v is None:
            raise self.err(node, f"{what} names must be identifiers; YAML read this one as "
                                 f"{describe(v)} ({YAML_WORDS[v]} are not names in YAML): "
                                 "choose another name or quote it")
        if not isinstance(v, str) or not NAME_RE.match(v):
            raise self.err(node, f"{what} names must be identifiers (letters, digits, '_', "
                                 f"starting with a letter); got {v!r}")
        if v.endswith("_") or v.startswith("lg_"):
            raise self.err(node, f"name '{v}': names ending in '_' or starting with 'lg_' are "
                                 "reserved for lyapgen's intermediate quantities")
        if keyword.iskeyword(v) or v in C_KEYWORDS:
            raise self.err(node, f"name '{v}' is a Python or C keyword")
        if len(v) > MAX_NAME:
            raise self.err(node, f"name '{v[:20]}...' is {len(v)} characters long "
                                 f"(limit {MAX_NAME})")
        if v in RESERVED or v in GENERATOR_NAMES:
            raise self.err(node, f"name '{v}' is reserved (a function, a constant, or a name the "
                                 "generated code uses)")
        clash = self.generated_clash(v)
        if clash:
            raise self.err(node, f"name '{v}' is reserved: {clash}; rename it")
        if v in self.declared:
            raise self.err(node, f"name '{v}' is declared twice (also at {self.declared[v]})")
        self.declared[v] = node.path
        return v

    def generated_clash(self, v: str):
        """Why ``v`` would collide with a name lyapgen generates, or None."""
        if re.fullmatch(r"yr\d*(_d\d+)?", v):
            return ("the generated code names the references and their derivatives yr, yr_d1, "
                    "..., yr1, yr1_d1, ...")
        if re.fullmatch(r".+_hat\d*", v):
            return "names ending in '_hat' name the parameter estimates"
        if self.kind == "mechanical" and re.fullmatch(r".+_d(_d\d+)?", v):
            return "names ending in '_d' or '_d_d<k>' name the reference of a coordinate"
        for g in self.method.gains:
            if re.fullmatch(re.escape(g) + r"(\d+|_\d+_\d+)?", v):
                return (f"method {self.method.name} has a gain '{g}' (generated names {g}, {g}1, "
                        f"{g}_1_1, ...)")
        return None

    # -- the plant -------------------------------------------------------------
    def plant(self) -> Plant:
        """Read the whole file: header, method, names, dynamics or energies, options."""
        root = self.root
        root.require_map("a mapping of plant keys (name, states, dynamics, design, ...)")
        root.check_keys(TOP_KEYS, required=("name", "inputs", "design"))
        name, description = self.header()
        design = self.method_row()
        mechanical = self.kind == "mechanical"
        self.check_plant_kind()
        coordinates = velocities = actuators = ()
        if mechanical:
            coordinates, velocities = self.coordinates()
            actuators = self.actuators(coordinates)
            states = coordinates + velocities + tuple(a.current for a in actuators)
        else:
            snames = self.name_list(root.get("states"), "state")
            states = tuple(sp.Symbol(n, real=True) for n in snames)
        inames = self.name_list(root.get("inputs"), "input")
        inputs = tuple(sp.Symbol(n, real=True) for n in inames)
        if actuators and len(inputs) != len(actuators):
            raise self.err(root.get("inputs"), f"a mechanical plant with actuators takes one "
                                               f"voltage per motor: {len(actuators)} motors "
                                               f"(actuators), {len(inputs)} inputs")
        if mechanical and len(inputs) != len(coordinates):
            raise self.err(root.get("inputs"), f"a mechanical plant takes one generalised force "
                                               f"per coordinate: {len(coordinates)} coordinates, "
                                               f"{len(inputs)} inputs")
        parameters = self.parameters(root.get("parameters"))
        names = {s.name: s for s in states + inputs}
        names.update({p.name: p.symbol for p in parameters})
        known = {p.symbol: p.value for p in parameters if not p.unknown}
        plant_kw = dict(
            name=name, description=description, file=self.file, sha256=self.sha,
            kind=self.kind, states=states, inputs=inputs, parameters=parameters,
            method=self.method.name, coordinates=coordinates, velocities=velocities,
            dynamics=None, kinetic_energy=None, potential_energy=None, inertia_matrix=None,
            actuators=actuators)
        if mechanical:
            plant_kw.update(self.energies(names, inputs, velocities, known, len(coordinates),
                                          tuple(a.current for a in actuators)))
        else:
            plant_kw["dynamics"] = self.dynamics(states, names, known)
        outputs = self.outputs(states, names)
        plant_kw["outputs"] = outputs
        plant_kw["output"] = outputs[0] if outputs else None
        ctx = Context(self.file, self.method, design, states, parameters, inputs)
        plant_kw["options"] = read_options(ctx)
        snode = root.get("simulation")
        if snode is not None:
            plant_kw["simulation"] = self.simulation(snode, states, parameters, coordinates, names,
                                                      outputs, inputs)
        plant_kw["lines"] = subtree_lines(root)
        return Plant(**plant_kw)

    def header(self):
        """``name`` (a module name) and ``description``."""
        root = self.root
        name_node = root.get("name")
        name = name_node.value
        if not isinstance(name, str) or not re.match(r"^[A-Za-z_][A-Za-z0-9_]*$", name) \
                or keyword.iskeyword(name):
            raise self.err(name_node, f"the plant name must be a Python identifier (it names "
                                      f"<name>.py and <name>.c); got {describe(name)}")
        if len(name) > MAX_NAME:
            raise self.err(name_node, f"the plant name is {len(name)} characters long "
                                      f"(limit {MAX_NAME})")
        if name in SHADOWED_MODULES:
            raise self.err(name_node, f"the plant name '{name}' would generate {name}.py, which "
                                      f"shadows the Python module '{name}'; choose another name")
        desc_node = root.get("description")
        description = "" if desc_node is None or desc_node.value is None else desc_node.value
        if not isinstance(description, str):
            raise self.err(desc_node, f"description must be text, got {describe(description)}")
        return name, description

    def method_row(self) -> YNode:
        """Find ``design.method`` in the method table and refuse keys it does not take."""
        design = self.root.get("design")
        design.require_map("a mapping with at least 'method'")
        if design.get("method") is None:
            raise design.missing("method")
        mnode = design.get("method")
        method = mnode.value
        if not isinstance(method, str):
            raise self.err(mnode, f"method must be one of {', '.join(METHODS)}; got "
                                  f"{describe(method)}")
        if method not in METHODS:
            hint = difflib.get_close_matches(str(method), METHODS, n=1)
            raise self.err(mnode, f"unknown method {method!r}" +
                           (f"; did you mean '{hint[0]}'?" if hint else
                            f"; one of: {', '.join(METHODS)}"))
        self.method = METHODS[method]
        self.kind = self.method.kind
        design.check_keys(self.method.keys)
        return design

    def check_plant_kind(self) -> None:
        """A mechanical method takes coordinates and energies; the others states/dynamics."""
        root, method = self.root, self.method.name
        if self.kind == "mechanical":
            for key in ("states", "dynamics"):
                if root.get(key) is not None:
                    raise self.err(root.get(key), f"method {method} takes a mechanical plant: give "
                                                  "'coordinates' and energies instead of '"
                                                  f"{key}'")
            if root.get("coordinates") is None:
                raise root.missing("coordinates")
        else:
            for key in ("coordinates", "kinetic_energy", "potential_energy", "inertia_matrix",
                        "actuators"):
                if root.get(key) is not None:
                    raise self.err(root.get(key), f"'{key}' belongs to mechanical plants (methods "
                                                  f"{', '.join(MECHANICAL)}), not {method}")
            for key in ("states", "dynamics"):
                if root.get(key) is None:
                    raise root.missing(key)

    def coordinates(self):
        """The coordinates q and their velocities q_dot (declared as names)."""
        cnode = self.root.get("coordinates")
        cnames = self.name_list(cnode, "coordinate")
        vel = []
        for n in cnames:
            vn = f"{n}_dot"
            if vn in self.declared:
                raise self.err(cnode, f"velocity name '{vn}' clashes with a declared name")
            self.declared[vn] = "coordinates"
            vel.append(sp.Symbol(vn, real=True))
        return tuple(sp.Symbol(n, real=True) for n in cnames), tuple(vel)

    def actuators(self, coordinates) -> tuple:
        """``actuators``: one motor per coordinate, L i' = −R i + v, torque K_t i (or ())."""
        anode = self.root.get("actuators")
        if anode is None:
            return ()
        cnames = [c.name for c in coordinates]
        motors = anode.require_map("a mapping: one motor per coordinate ("
                                   + ", ".join(f"{c}: {{inductance: L, resistance: R, "
                                               f"torque_constant: K_t}}" for c in cnames[:1])
                                   + ", ...)")
        anode.check_keys(cnames)
        missing = [c for c in cnames if c not in motors]
        if missing:
            raise self.err(anode, f"{len(motors)} motor(s) for {len(cnames)} coordinates: "
                                  f"{', '.join(missing)} {'has' if len(missing) == 1 else 'have'}"
                                  " no motor; every coordinate needs one (the design commands a "
                                  "torque on each coordinate through its motor current)")
        out = []
        for k, c in enumerate(coordinates):
            mnode = motors[c.name]
            mnode.require_map("a mapping with inductance, resistance, torque_constant (and "
                              "optionally current: the current's name)")
            mnode.check_keys(ACTUATOR_KEYS, required=ACTUATOR_KEYS[1:])
            cur = mnode.get("current")
            if cur is None:
                cur = YNode(f"i{k + 1}", mnode.head_line, mnode.child_path("current"), self.file)
            name = self.identifier(cur, "current")
            ind = number(mnode.get("inductance"), "the inductance L (a number, henry)")
            if not ind > 0:
                raise self.err(mnode.get("inductance"), f"the inductance of {c.name}'s motor "
                                                        f"must be positive, got {ind} (the "
                                                        "design's V has ½ L z²)")
            res = number(mnode.get("resistance"), "the resistance R (a number, ohm)")
            if res < 0:
                raise self.err(mnode.get("resistance"), f"the resistance of {c.name}'s motor "
                                                        f"cannot be negative, got {res}")
            kt = number(mnode.get("torque_constant"), "the torque constant K_t (a number)")
            if kt == 0:
                raise self.err(mnode.get("torque_constant"), f"the torque constant of "
                                                             f"{c.name}'s motor is 0: K_t must "
                                                             "be invertible (each motor's "
                                                             "constant nonzero) so that a "
                                                             "current can command the torque")
            out.append(Actuator(c, sp.Symbol(name, real=True), ind, res, kt))
        return tuple(out)

    def dynamics(self, states, names, known) -> tuple:
        """x' = f(x, u, θ), one expression per state, known parameters replaced."""
        dnode = self.root.get("dynamics")
        dnode.require_map("a mapping: one expression per state")
        dnode.check_keys([s.name for s in states], required=[s.name for s in states])
        return tuple(expression(dnode.get(s.name), names, HINT, {"t": T_ONLY}).xreplace(known)
                     for s in states)

    def energies(self, names, inputs, velocities, known, n, currents=()) -> dict:
        """kinetic_energy or inertia_matrix (symmetric), and potential_energy."""
        root = self.root
        ke, pe, im = (root.get(k) for k in ("kinetic_energy", "potential_energy",
                                            "inertia_matrix"))
        if ke is None and im is None:
            raise self.err(root, "a mechanical plant needs 'kinetic_energy' or 'inertia_matrix'")
        if ke is not None and im is not None:
            raise self.err(im, "give either 'kinetic_energy' or 'inertia_matrix', not both")
        if pe is None:
            raise root.missing("potential_energy")
        no_u = {k: v for k, v in names.items() if v not in inputs and v not in currents}
        no_vel = {k: v for k, v in no_u.items() if v not in velocities}
        why = {"t": T_ONLY}
        why.update({s.name: "the energies and the inertia matrix cannot depend on the inputs"
                    for s in inputs})
        why.update({s.name: "the energies and the inertia matrix cannot depend on the motor "
                            "currents" for s in currents})
        why_pos = dict(why)
        why_pos.update({s.name: "this expression depends on the coordinates (and parameters) "
                                "only, not on the velocities" for s in velocities})
        out = dict(kinetic_energy=None, inertia_matrix=None)
        if ke is not None:
            out["kinetic_energy"] = expression(ke, no_u, HINT, why).xreplace(known)
        if im is not None:
            out["inertia_matrix"] = self.inertia_matrix(im, no_vel, why_pos, known, n)
        out["potential_energy"] = expression(pe, no_vel, HINT, why_pos).xreplace(known)
        return out

    def inertia_matrix(self, im, names, why, known, n) -> sp.Matrix:
        rows = im.require_seq("a list of rows")
        if len(rows) != n:
            raise self.err(im, f"the inertia matrix needs {n} rows, got {len(rows)}")
        mat = []
        for row in rows:
            cells = row.require_seq("a row (a list of expressions)")
            if len(cells) != n:
                raise self.err(row, f"each row needs {n} entries, got {len(cells)}")
            mat.append([expression(c, names, HINT, why).xreplace(known) for c in cells])
        inertia = sp.Matrix(mat)
        for i in range(n):
            for j in range(i + 1, n):
                if sp.expand(inertia[i, j] - inertia[j, i]) != 0:
                    raise self.err(rows[i].value[j], f"the inertia matrix must be "
                                   f"symmetric: entry [{i + 1}][{j + 1}] = {inertia[i, j]} "
                                   f"differs from entry [{j + 1}][{i + 1}] = "
                                   f"{inertia[j, i]}")
        return inertia

    def outputs(self, states, names) -> tuple:
        """The tracked states (``output``: one state or a list), () to regulate x to 0."""
        onode = self.root.get("output")
        if onode is None:
            return ()
        if self.kind == "mechanical":
            raise self.err(onode, "mechanical plants track every coordinate; give the reference "
                                  "per coordinate under simulation.reference instead of 'output'")
        items = onode.value if onode.is_seq else [onode]
        if onode.is_seq and not items:
            raise self.err(onode, "output: an empty list; omit the key to regulate")
        for item in items:
            if not isinstance(item.value, str) or item.value not in [s.name for s in states]:
                raise self.err(item, f"output must be one of the states "
                                     f"({', '.join(s.name for s in states)}), got "
                                     f"{describe(item.value)} (several outputs: a list of "
                                     f"states)")
        outputs = tuple(names[i.value] for i in items)
        if len(set(outputs)) != len(outputs):
            raise self.err(onode, "output names a state twice")
        method = self.method.name
        if len(outputs) > 1 and method not in MULTI_OUTPUT:
            raise self.err(onode, f"method {method} tracks one output; several outputs "
                                  f"(one per chain, or per command of a multi-input reference "
                                  f"model) are for {', '.join(MULTI_OUTPUT)}")
        return outputs

    def parameters(self, node) -> tuple:
        if node is None:
            return ()
        params = []
        if node.value is None:
            return ()
        for pname, pnode in node.require_map("a mapping of parameter names").items():
            key = YNode(pname, node.key_lines.get(pname), pnode.path, self.file)
            self.identifier(key, "parameter")
            if pnode.is_map:
                pnode.check_keys(PARAM_KEYS)
                unode = pnode.get("unknown")
                # {value: 2} is a known constant; any other mapping describes an unknown one
                unknown = (pnode.get("value") is None) if unode is None else unode.value
                if not isinstance(unknown, bool):
                    raise self.err(unode, f"unknown must be true or false, got {describe(unknown)}")
                sign = None
                snode = pnode.get("sign")
                if snode is not None:
                    sign = snode.value
                    if not isinstance(sign, str) or sign not in ("positive", "negative"):
                        raise self.err(snode, f"sign must be 'positive' or 'negative', got "
                                              f"{describe(sign)}")
                bounds = None
                bnode = pnode.get("bounds")
                if bnode is not None:
                    items = bnode.require_seq("a list [lower, upper]")
                    if len(items) != 2:
                        raise self.err(bnode, "bounds must be [lower, upper]")
                    lo, hi = (number(i) for i in items)
                    if not lo < hi:
                        raise self.err(bnode, "bounds must satisfy lower < upper, got "
                                              f"[{lo}, {hi}]")
                    if sign == "positive" and hi <= 0 or sign == "negative" and lo >= 0:
                        raise self.err(bnode, f"bounds [{lo}, {hi}] contradict sign: {sign}")
                    bounds = (lo, hi)
                nnode = pnode.get("nominal")
                nominal = sp.Integer(0) if nnode is None else number(nnode)
                vnode = pnode.get("value")
                value = None
                if unknown:
                    if vnode is not None:
                        raise self.err(vnode, "an unknown parameter has no 'value'; give its true "
                                              "value under simulation.parameters")
                else:
                    if vnode is None:
                        raise pnode.missing("value")
                    value = number(vnode)
                    for k in ("nominal", "bounds", "sign"):
                        if pnode.get(k) is not None:
                            raise self.err(pnode.get(k), f"'{k}' is for unknown parameters")
                if sign == "positive" and nominal <= 0 and nnode is not None:
                    raise self.err(nnode, "nominal value contradicts sign: positive")
                if sign == "negative" and nominal >= 0 and nnode is not None:
                    raise self.err(nnode, "nominal value contradicts sign: negative")
                if bounds and not (bounds[0] <= nominal <= bounds[1]):
                    raise self.err(nnode or pnode,
                                   f"nominal value {nominal} lies outside the bounds")
                assumptions = {"real": True}
                if sign == "positive":
                    assumptions["positive"] = True
                elif sign == "negative":
                    assumptions["negative"] = True
                sym = sp.Symbol(pname, **assumptions)
                params.append(Parameter(pname, sym, unknown, value, nominal, sign, bounds))
            else:
                value = number(pnode, f"parameter {pname}: a number (a known constant) or a "
                                           "mapping (unknown: true, nominal: ...)")
                params.append(Parameter(pname, sp.Symbol(pname, real=True), False, value))
        return tuple(params)

    def simulation(self, node, states, parameters, coordinates, names,
                   outputs=(), inputs=()) -> SimulationSpec:
        node.require_map("a mapping")
        node.check_keys(SIM_KEYS, required=("x0", "t_final"))
        true = {}
        pnode = node.get("parameters")
        unknown = {p.name: p for p in parameters if p.unknown}
        if pnode is not None:
            if pnode.value is None:
                pnode.value = {}
            pnode.require_map("a mapping of unknown parameter names to true values")
            known = {p.name for p in parameters if not p.unknown}
            for k, v in pnode.value.items():
                if k in known:
                    raise PlantError(Problem(self.file, v.path, pnode.key_lines.get(k, v.line),
                                             f"'{k}' is a known parameter (its value is given "
                                             "under parameters); simulation.parameters holds "
                                             "the true values of the unknown ones"))
            pnode.check_keys(list(unknown))
            for k, v in pnode.value.items():
                true[unknown[k].symbol] = number(v, f"the true value of {k} (a number)")
                p = unknown[k]
                if p.sign == "positive" and true[p.symbol] <= 0 or \
                        p.sign == "negative" and true[p.symbol] >= 0:
                    raise self.err(v, f"true value contradicts the declared sign of {k}")
                if p.bounds and not (p.bounds[0] <= true[p.symbol] <= p.bounds[1]):
                    raise self.err(v, f"true value {true[p.symbol]} of {k} lies outside its "
                                      f"declared bounds [{p.bounds[0]}, {p.bounds[1]}]")
        for p in unknown.values():
            if p.symbol not in true:
                true[p.symbol] = p.nominal
        x0n = node.get("x0")
        items = x0n.require_seq("a list of initial states")
        if len(items) != len(states):
            raise self.err(x0n, f"x0 needs {len(states)} values (one per state "
                                f"{', '.join(s.name for s in states)}), got {len(items)}")
        x0 = tuple(number(i) for i in items)
        xi0 = None
        xin = node.get("xi0")
        if xin is not None and xin.value is not None:
            xi0 = tuple(number(i) for i in xin.require_seq("a list or null"))
        tfn = node.get("t_final")
        t_final = number(tfn)
        if t_final <= 0:
            raise self.err(tfn, "t_final must be positive")
        if t_final > MAX_T_FINAL:
            raise self.err(tfn, f"t_final = {t_final} is absurdly long (limit {MAX_T_FINAL})")
        t = sp.Symbol("t", real=True)
        reference = None
        rnode = node.get("reference")
        if rnode is not None:
            if coordinates:
                rnode.require_map("a mapping: one expression in t per coordinate")
                cnames = [c.name for c in coordinates]
                rnode.check_keys(cnames, required=cnames)
                reference = tuple(expression(rnode.get(c), {"t": t}, "a reference may use only t")
                                  for c in cnames)
            elif len(outputs) > 1:
                out = [o.name for o in outputs]
                rnode.require_map(f"a mapping: one expression in t per output ({', '.join(out)})")
                rnode.check_keys(out, required=out)
                reference = tuple(expression(rnode.get(o), {"t": t}, "a reference may use only t")
                                  for o in out)
            else:
                if rnode.is_map:
                    raise self.err(rnode, "expected one expression in t (a mapping is for "
                                          "several outputs, one per output, or for mechanical "
                                          "plants, one per coordinate)")
                reference = expression(rnode, {"t": t}, "a reference may use only t")
        disturbance = self.sim_disturbance(node.get("disturbance"), states, names, t, inputs)
        return SimulationSpec(true, x0, xi0, t_final, reference, disturbance,
                              checks=self.sim_checks(node.get("checks")))

    def sim_disturbance(self, dnode, states, names, t, inputs=()):
        """``simulation.disturbance``: one matched δ(x, t) (enters as u + δ on every input),
        a list of one matched δ_j(x, t) per input (u_j + δ_j; a tuple), or a mapping from
        state names to additive terms ({x2: 0.3}); None if absent."""
        if dnode is None:
            return None
        dn = {s.name: names[s.name] for s in states}
        dn["t"] = t
        hint = "a disturbance may use the states and t"
        if dnode.is_seq:
            items = dnode.value
            if len(items) != len(inputs):
                raise self.err(dnode, f"a list disturbance gives one matched δ_j(x, t) per input "
                                      f"({', '.join(u.name for u in inputs)}): {len(inputs)} "
                                      f"expressions, got {len(items)}")
            out = tuple(expression(i, dn, hint) for i in items)
            return out[0] if len(out) == 1 else out
        if not dnode.is_map:
            return expression(dnode, dn, hint)
        dnode.check_keys([s.name for s in states])
        return {names[k]: expression(dnode.get(k), dn, hint) for k in dnode.value}

    def sim_checks(self, cnode) -> dict:
        """``simulation.checks``: positive numbers for the performance limits."""
        if cnode is None or cnode.value is None:
            return {}
        cnode.require_map("a mapping of performance limits (" + ", ".join(CHECK_KEYS) + ")")
        cnode.check_keys(CHECK_KEYS)
        out = {}
        for k in cnode.value:
            v = number(cnode.get(k), f"{k}: a positive number")
            if v <= 0:
                raise self.err(cnode.get(k), f"{k} must be positive, got {v}")
            out[k] = v
        return out
