"""Read and validate a plant file (SPEC §1)."""
from __future__ import annotations

import hashlib
import keyword
import re
from pathlib import Path

import sympy as sp

from ..errors import PlantError, Problem
from .expr import RESERVED, parse_expression
from .methods import METHODS
from .model import Parameter, Plant, SimulationSpec
from .yamlsrc import YNode, load_yaml

TOP_KEYS = ("name", "description", "states", "inputs", "parameters", "dynamics", "output",
            "design", "simulation", "coordinates", "kinetic_energy", "potential_energy",
            "inertia_matrix")
SIM_KEYS = ("parameters", "x0", "xi0", "t_final", "reference", "disturbance")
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
        data = path.read_bytes()
    except OSError as exc:
        raise PlantError(Problem(file, "", None, f"cannot read the plant file: {exc.strerror}")) from None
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

    # -- basic values ----------------------------------------------------------
    def err(self, node: YNode, msg: str) -> PlantError:
        return node.error(msg)

    def name_list(self, node: YNode, what: str, allow_empty=False) -> list:
        items = node.require_seq(f"a list of {what} names")
        if not items and not allow_empty:
            raise self.err(node, f"the list of {what} is empty")
        names = []
        for item in items:
            names.append(self.identifier(item, what))
        return names

    def identifier(self, node: YNode, what: str) -> str:
        v = node.value
        if not isinstance(v, str) or not NAME_RE.match(v):
            raise self.err(node, f"{what} names must be identifiers (letters, digits, '_', "
                                 f"starting with a letter); got {v!r}")
        if v.endswith("_") or v.startswith("lg_"):
            raise self.err(node, f"name '{v}': names ending in '_' or starting with 'lg_' are "
                                 "reserved for lyapgen's intermediate quantities")
        if keyword.iskeyword(v) or v in C_KEYWORDS:
            raise self.err(node, f"name '{v}' is a Python or C keyword")
        if v in RESERVED or v in GENERATOR_NAMES:
            raise self.err(node, f"name '{v}' is reserved (a function, a constant, or a name the "
                                 "generated code uses)")
        if v in self.declared:
            raise self.err(node, f"name '{v}' is declared twice (also at {self.declared[v]})")
        self.declared[v] = node.path
        return v

    def number(self, node: YNode, what: str = "a number") -> sp.Rational:
        expr = parse_expression(node.value, {}, file=self.file, path=node.path, line=node.line)
        if not expr.is_number or not expr.is_real:
            raise self.err(node, f"expected {what}, got {node.value!r}")
        return expr

    def expr(self, node: YNode, names: dict, hint: str = "") -> sp.Expr:
        if node.is_map or node.is_seq:
            raise self.err(node, "expected an expression (a string or a number)")
        return parse_expression(node.value, names, file=self.file, path=node.path,
                                line=node.line, allowed_hint=hint)

    # -- the plant -------------------------------------------------------------
    def plant(self) -> Plant:
        root = self.root
        root.require_map("a mapping of plant keys (name, states, dynamics, design, ...)")
        root.check_keys(TOP_KEYS, required=("name", "inputs", "design"))
        name_node = root.get("name")
        name = name_node.value
        if not isinstance(name, str) or not re.match(r"^[A-Za-z_][A-Za-z0-9_]*$", name) \
                or keyword.iskeyword(name):
            raise self.err(name_node, f"the plant name must be a Python identifier (it names "
                                      f"<name>.py and <name>.c); got {name!r}")
        desc_node = root.get("description")
        description = "" if desc_node is None else desc_node.value
        if desc_node is not None and not isinstance(description, str):
            raise self.err(desc_node, "description must be text")

        design = root.get("design")
        design.require_map("a mapping with at least 'method'")
        if design.get("method") is None:
            raise design.missing("method")
        mnode = design.get("method")
        method = mnode.value
        if method not in METHODS:
            import difflib
            hint = difflib.get_close_matches(str(method), METHODS, n=1)
            raise self.err(mnode, f"unknown method {method!r}" +
                           (f"; did you mean '{hint[0]}'?" if hint else
                            f"; one of: {', '.join(METHODS)}"))
        info = METHODS[method]
        design.check_keys(info.keys)
        gnode = design.get("gains")
        if gnode is not None:
            gnode.require_map("a mapping of gain names to values")
            gnode.check_keys(info.gains)
        canc_node = design.get("cancellation")
        cancellation = "full"
        if canc_node is not None:
            cancellation = canc_node.value
            if cancellation not in ("full", "selective"):
                raise self.err(canc_node, f"cancellation must be 'full' or 'selective', got {cancellation!r}")

        mechanical = info.kind == "mechanical"
        has_coords = root.get("coordinates") is not None
        if mechanical:
            for key in ("states", "dynamics"):
                if root.get(key) is not None:
                    raise self.err(root.get(key), f"method {method} takes a mechanical plant: give "
                                                  "'coordinates' and energies instead of '"
                                                  f"{key}'")
            if not has_coords:
                raise root.missing("coordinates")
        else:
            for key in ("coordinates", "kinetic_energy", "potential_energy", "inertia_matrix"):
                if root.get(key) is not None:
                    raise self.err(root.get(key), f"'{key}' belongs to mechanical plants "
                                                  f"(methods robot_pd, robot_adaptive), not {method}")
            for key in ("states", "dynamics"):
                if root.get(key) is None:
                    raise root.missing(key)

        # names
        coordinates = velocities = ()
        if mechanical:
            cnames = self.name_list(root.get("coordinates"), "coordinate")
            coordinates = tuple(sp.Symbol(n, real=True) for n in cnames)
            vel = []
            for n in cnames:
                vn = f"{n}_dot"
                if vn in self.declared:
                    raise self.err(root.get("coordinates"), f"velocity name '{vn}' clashes with a declared name")
                self.declared[vn] = "coordinates"
                vel.append(sp.Symbol(vn, real=True))
            velocities = tuple(vel)
            states = coordinates + velocities
        else:
            snames = self.name_list(root.get("states"), "state")
            states = tuple(sp.Symbol(n, real=True) for n in snames)
        inames = self.name_list(root.get("inputs"), "input")
        inputs = tuple(sp.Symbol(n, real=True) for n in inames)
        if mechanical and len(inputs) != len(coordinates):
            raise self.err(root.get("inputs"), f"a mechanical plant takes one generalised force per "
                                               f"coordinate: {len(coordinates)} coordinates, "
                                               f"{len(inputs)} inputs")
        parameters = self.parameters(root.get("parameters"))
        known = {p.symbol: p.value for p in parameters if not p.unknown}
        names = {s.name: s for s in states + inputs}
        names.update({p.name: p.symbol for p in parameters})
        hint = "declare it under states, inputs or parameters"

        dynamics = None
        kinetic = potential = inertia = None
        if not mechanical:
            dnode = root.get("dynamics")
            dnode.require_map("a mapping: one expression per state")
            dnode.check_keys([s.name for s in states], required=[s.name for s in states])
            dyn = []
            for s in states:
                node = dnode.get(s.name)
                e = self.expr(node, names, hint)
                dyn.append(e.xreplace(known))
            dynamics = tuple(dyn)
        else:
            q_names = dict(names)
            ke = root.get("kinetic_energy")
            pe = root.get("potential_energy")
            im = root.get("inertia_matrix")
            if ke is None and im is None:
                raise self.err(root, "a mechanical plant needs 'kinetic_energy' or 'inertia_matrix'")
            if ke is not None and im is not None:
                raise self.err(im, "give either 'kinetic_energy' or 'inertia_matrix', not both")
            if pe is None:
                raise root.missing("potential_energy")
            no_u = {k: v for k, v in q_names.items() if v not in inputs}
            if ke is not None:
                kinetic = self.expr(ke, no_u, hint).xreplace(known)
            if im is not None:
                rows = im.require_seq("a list of rows")
                n = len(coordinates)
                if len(rows) != n:
                    raise self.err(im, f"the inertia matrix needs {n} rows, got {len(rows)}")
                mat = []
                no_vel = {k: v for k, v in no_u.items() if v not in velocities}
                for row in rows:
                    cells = row.require_seq("a row (a list of expressions)")
                    if len(cells) != n:
                        raise self.err(row, f"each row needs {n} entries, got {len(cells)}")
                    mat.append([self.expr(c, no_vel, hint).xreplace(known) for c in cells])
                inertia = sp.Matrix(mat)
            no_vel = {k: v for k, v in no_u.items() if v not in velocities}
            potential = self.expr(pe, no_vel, hint).xreplace(known)

        output = None
        onode = root.get("output")
        if onode is not None:
            if mechanical:
                raise self.err(onode, "mechanical plants track every coordinate; give the reference "
                                      "per coordinate under simulation.reference instead of 'output'")
            if onode.value not in [s.name for s in states]:
                raise self.err(onode, f"output must be one of the states "
                                      f"({', '.join(s.name for s in states)}), got {onode.value!r}")
            output = names[onode.value]

        plant_kw = dict(
            name=name, description=description, file=self.file, sha256=self.sha,
            kind=info.kind, states=states, inputs=inputs, parameters=parameters,
            dynamics=dynamics, output=output, method=method, cancellation=cancellation,
            design_node=design, root=root, coordinates=coordinates, velocities=velocities,
            kinetic_energy=kinetic, potential_energy=potential, inertia_matrix=inertia)
        snode = root.get("simulation")
        if snode is not None:
            plant_kw["simulation"] = self.simulation(snode, states, parameters, coordinates, names)
        return Plant(**plant_kw)

    def parameters(self, node) -> tuple:
        if node is None:
            return ()
        params = []
        for pname, pnode in node.require_map("a mapping of parameter names").items():
            key = YNode(pname, node.key_lines.get(pname), pnode.path, self.file)
            self.identifier(key, "parameter")
            if pnode.is_map:
                pnode.check_keys(PARAM_KEYS)
                unode = pnode.get("unknown")
                unknown = True if unode is None else unode.value
                if not isinstance(unknown, bool):
                    raise self.err(unode, "unknown must be true or false")
                sign = None
                snode = pnode.get("sign")
                if snode is not None:
                    sign = snode.value
                    if sign not in ("positive", "negative"):
                        raise self.err(snode, f"sign must be 'positive' or 'negative', got {sign!r}")
                bounds = None
                bnode = pnode.get("bounds")
                if bnode is not None:
                    items = bnode.require_seq("a list [lower, upper]")
                    if len(items) != 2:
                        raise self.err(bnode, "bounds must be [lower, upper]")
                    lo, hi = (self.number(i) for i in items)
                    if not lo < hi:
                        raise self.err(bnode, f"bounds must satisfy lower < upper, got [{lo}, {hi}]")
                    bounds = (lo, hi)
                nnode = pnode.get("nominal")
                nominal = sp.Integer(0) if nnode is None else self.number(nnode)
                vnode = pnode.get("value")
                value = None
                if unknown:
                    if vnode is not None:
                        raise self.err(vnode, "an unknown parameter has no 'value'; give its true "
                                              "value under simulation.parameters")
                else:
                    if vnode is None:
                        raise pnode.missing("value")
                    value = self.number(vnode)
                    for k in ("nominal", "bounds", "sign"):
                        if pnode.get(k) is not None:
                            raise self.err(pnode.get(k), f"'{k}' is for unknown parameters")
                if sign == "positive" and nominal <= 0 and nnode is not None:
                    raise self.err(nnode, "nominal value contradicts sign: positive")
                if sign == "negative" and nominal >= 0 and nnode is not None:
                    raise self.err(nnode, "nominal value contradicts sign: negative")
                if bounds and not (bounds[0] <= nominal <= bounds[1]):
                    raise self.err(nnode or pnode, f"nominal value {nominal} lies outside the bounds")
                assumptions = {"real": True}
                if sign == "positive":
                    assumptions["positive"] = True
                elif sign == "negative":
                    assumptions["negative"] = True
                sym = sp.Symbol(pname, **assumptions)
                params.append(Parameter(pname, sym, unknown, value, nominal, sign, bounds))
            else:
                value = self.number(pnode, "a number (a known parameter) or a mapping "
                                           "(unknown: true, nominal: ...)")
                params.append(Parameter(pname, sp.Symbol(pname, real=True), False, value))
        return tuple(params)

    def simulation(self, node, states, parameters, coordinates, names) -> SimulationSpec:
        node.require_map("a mapping")
        node.check_keys(SIM_KEYS, required=("x0", "t_final"))
        true = {}
        pnode = node.get("parameters")
        unknown = {p.name: p for p in parameters if p.unknown}
        if pnode is not None:
            pnode.require_map("a mapping of unknown parameter names to true values")
            pnode.check_keys(list(unknown))
            for k, v in pnode.value.items():
                true[unknown[k].symbol] = self.number(v)
                p = unknown[k]
                if p.sign == "positive" and true[p.symbol] <= 0 or \
                        p.sign == "negative" and true[p.symbol] >= 0:
                    raise self.err(v, f"true value contradicts the declared sign of {k}")
        for k, p in unknown.items():
            if p.symbol not in true:
                true[p.symbol] = p.nominal
        x0n = node.get("x0")
        items = x0n.require_seq("a list of initial states")
        if len(items) != len(states):
            raise self.err(x0n, f"x0 needs {len(states)} values (one per state "
                                f"{', '.join(s.name for s in states)}), got {len(items)}")
        x0 = tuple(self.number(i) for i in items)
        xi0 = None
        xin = node.get("xi0")
        if xin is not None and xin.value is not None:
            xi0 = tuple(self.number(i) for i in xin.require_seq("a list or null"))
        tfn = node.get("t_final")
        t_final = self.number(tfn)
        if t_final <= 0:
            raise self.err(tfn, "t_final must be positive")
        t = sp.Symbol("t", real=True)
        reference = None
        rnode = node.get("reference")
        if rnode is not None:
            if coordinates:
                rnode.require_map("a mapping: one expression in t per coordinate")
                rnode.check_keys([c.name for c in coordinates], required=[c.name for c in coordinates])
                reference = tuple(self.expr(rnode.get(c.name), {"t": t}, "a reference may use only t")
                                  for c in coordinates)
            else:
                reference = self.expr(rnode, {"t": t}, "a reference may use only t")
        disturbance = None
        dnode = node.get("disturbance")
        if dnode is not None:
            dn = {s.name: names[s.name] for s in states}
            dn["t"] = t
            disturbance = self.expr(dnode, dn, "a disturbance may use the states and t")
        return SimulationSpec(true, x0, xi0, t_final, reference, disturbance, node)
