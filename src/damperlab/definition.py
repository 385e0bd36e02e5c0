"""Damper definition files: schema, units, validation and overrides.

A definition is a TOML file whose keys carry their unit in the name
(``bore_diameter_mm``).  This module reads it, applies ``--set`` overrides by
dotted key path, checks every value against the schema below and reports an
impossible value with the file, the line, the key, the value and the reason.
Conversion to SI happens once, in :func:`si`.

The schema is data: each entry is ``key: (unit, default, low, high, description)``
where ``default`` is ``REQUIRED`` for keys that must be given and ``low``/``high``
are inclusive physical bounds in the file's units.
"""

from __future__ import annotations

import copy
import difflib
import re
import tomllib
from pathlib import Path

from .errors import DefinitionError

REQUIRED = object()

# Valves of the twin-tube template, numbered as the thesis's K1..K4 (PHYSICS.md).
VALVES = {
    "piston_rebound": (1, "rebound", "compression", "piston rebound valve (R -> C)"),
    "piston_compression": (2, "compression", "rebound", "piston compression valve (C -> R)"),
    "base_compression": (3, "compression", "reservoir", "base compression valve (C -> O)"),
    "base_intake": (4, "reservoir", "compression", "base intake / check valve (O -> C)"),
}

# The mono-tube template: piston valves only; the gas sits behind a floating piston.
VALVES_MONO = {k: VALVES[k] for k in ("piston_rebound", "piston_compression")}

INF = float("inf")

SCHEMA = {
    "damper": {
        "name": ("", REQUIRED, None, None, "display name"),
        "template": ("", "twin_tube", None, None, "network template: twin_tube"),
        "description": ("", "", None, None, "free text"),
        "source": ("", "", None, None, "where the numbers come from"),
    },
    "geometry": {
        "bore_diameter_mm": ("mm", REQUIRED, 10.0, 100.0, "piston / inner tube bore"),
        "rod_diameter_mm": ("mm", REQUIRED, 5.0, 60.0, "piston rod diameter"),
        "stroke_mm": ("mm", REQUIRED, 10.0, 600.0, "usable stroke between the end stops; x = 0 at mid-stroke"),
        "rebound_chamber_length_mm": ("mm", REQUIRED, 0.0, 1000.0, "piston to rod guide at mid-stroke"),
        "compression_chamber_length_mm": ("mm", REQUIRED, 0.0, 1000.0, "piston to base valve at mid-stroke"),
        "dead_volume_rebound_cm3": ("cm3", 0.0, 0.0, 1000.0, "extra volume of the rebound chamber"),
        "dead_volume_compression_cm3": ("cm3", 0.0, 0.0, 1000.0, "extra volume of the compression chamber"),
        "reservoir_outer_diameter_mm": ("mm", REQUIRED, 10.0, 200.0, "inner diameter of the outer tube"),
        "inner_tube_outer_diameter_mm": ("mm", REQUIRED, 10.0, 200.0, "outer diameter of the inner tube"),
        "reservoir_length_mm": ("mm", REQUIRED, 10.0, 2000.0, "length of the reservoir annulus"),
        "dead_volume_reservoir_cm3": ("cm3", 0.0, 0.0, 1000.0, "extra reservoir volume (base valve geometry)"),
        "inner_tube_wall_mm": ("mm", 1.2, 0.1, 20.0, "inner tube wall thickness (wall compliance)"),
        "wall_young_modulus_GPa": ("GPa", 206.0, 1.0, 500.0, "tube material Young's modulus"),
        "wall_poisson_ratio": ("", 0.3, 0.0, 0.5, "tube material Poisson ratio"),
        "housing_length_mm": ("mm", 0.0, 0.0, 3000.0, "housing length (thesis 4.1.2), informational"),
        "rod_length_mm": ("mm", 0.0, 0.0, 3000.0, "rod length to the first stop (thesis 4.1.2), informational"),
        "stop_position_mm": ("mm", 0.0, 0.0, 3000.0, "stop position on the rod, informational"),
    },
    "oil": {
        "density_kg_m3": ("kg/m3", 870.0, 600.0, 1200.0, "density at 15 degC and 1 atm"),
        "viscosity_40degC_cSt": ("cSt", 20.0, 0.5, 2000.0, "kinematic viscosity at 40 degC"),
        "viscosity_100degC_cSt": ("cSt", 5.0, 0.2, 500.0, "kinematic viscosity at 100 degC"),
        "bulk_modulus_bar": ("bar", 15000.0, 1000.0, 40000.0, "bulk modulus of gas-free oil at 15 degC"),
        "bulk_modulus_temperature_bar_per_K": ("bar/K", -80.0, -1000.0, 0.0, "change of bulk modulus per kelvin"),
        "entrained_gas_fraction": ("", 0.002, 1e-9, 0.3, "free gas volume fraction at 1 atm (alpha0)"),
        "vapour_pressure_bar": ("bar", 0.02, 1e-5, 0.9, "absolute vapour / gas-release pressure"),
        "thermal_expansion_per_K": ("1/K", 7e-4, 0.0, 5e-3, "volumetric thermal expansion"),
        "temperature_degC": ("degC", 20.0, -40.0, 150.0, "oil temperature of the run"),
        "transition_reynolds": ("", 50.0, 1.0, 5000.0, "Reynolds number of the laminar-turbulent orifice blend"),
    },
    "gas": {
        "preload_bar_gauge": ("bar", REQUIRED, 0.0, 60.0, "gauge gas pressure at mid-stroke, at fill temperature"),
        "fill_temperature_degC": ("degC", 20.0, -40.0, 150.0, "temperature at which the preload holds"),
        "polytropic_exponent": ("", 1.0, 1.0, 1.67, "1 isothermal ... 1.4 adiabatic"),
        "oil_level_rel": ("", REQUIRED, 0.05, 0.95, "s_rel: fraction of the reservoir filled with oil at mid-stroke"),
    },
    "leakage": {
        "gap_mm": ("mm", 0.02, 1e-5, 0.5, "leakageGap: radial clearance between piston and tube"),
        "land_length_mm": ("mm", 8.0, 0.5, 100.0, "axial length of the piston land"),
    },
    "friction": {
        "coulomb_N": ("N", 30.0, 0.0, 2000.0, "seal Coulomb friction level"),
        "presliding_stiffness_N_per_mm": ("N/mm", 200.0, 0.0, 1e5, "seal elastic presliding stiffness"),
        "presliding_damping_Ns_per_m": ("N.s/m", 0.0, 0.0, 1e5, "seal presliding damping"),
        "viscous_Ns_per_m": ("N.s/m", 0.0, 0.0, 1e5, "viscous seal friction"),
        "moving_mass_kg": ("kg", 0.0, 0.0, 100.0, "mass between the load cell and the moving end"),
    },
    "thermal": {
        "heat_capacity_J_per_K": ("J/K", 0.0, 0.0, 1e6,
                                  "lumped heat capacity of oil and tubes; 0 keeps the oil temperature fixed"),
        "heat_transfer_W_per_K": ("W/K", 5.0, 0.0, 1e4, "conductance from the damper to ambient"),
        "ambient_temperature_degC": ("degC", 20.0, -40.0, 80.0, "ambient temperature"),
    },
    "solver": {
        "method": ("", "rodas4", None, None, "integrator: rodas4 (order 4, default), ros23 (order 2(3)) or bdf (orders 1-5, Newton)"),
        "rtol": ("", 1e-3, 1e-10, 0.1, "relative tolerance"),
        "atol_bar": ("bar", 0.01, 1e-9, 10.0, "absolute pressure tolerance"),
        "cosim_method": ("", "bdf", None, None,
                         "integrator of the co-simulation step (FMU doStep, rig): bdf (default), rodas4 or ros23"),
        "cosim_rtol": ("", 1e-4, 1e-10, 0.1, "relative tolerance of the co-simulation step"),
        "cosim_atol_bar": ("bar", 0.001, 1e-9, 10.0, "absolute pressure tolerance of the co-simulation step"),
    },
}

_SHARED_GEOMETRY = ("bore_diameter_mm", "rod_diameter_mm", "stroke_mm", "rebound_chamber_length_mm",
                    "dead_volume_rebound_cm3", "dead_volume_compression_cm3", "wall_young_modulus_GPa",
                    "wall_poisson_ratio", "housing_length_mm", "rod_length_mm")
MONO_GEOMETRY = {
    **{k: SCHEMA["geometry"][k] for k in _SHARED_GEOMETRY},
    "compression_chamber_length_mm": ("mm", REQUIRED, 0.0, 1000.0, "piston to floating piston at mid-stroke"),
    "gas_chamber_length_mm": ("mm", REQUIRED, 1.0, 1000.0, "floating piston to the tube end at mid-stroke"),
    "dead_volume_gas_cm3": ("cm3", 0.0, 0.0, 1000.0, "extra gas volume (e.g. a piggyback reservoir)"),
    "tube_wall_mm": ("mm", 2.0, 0.1, 20.0, "tube wall thickness (wall compliance)"),
}

MONO_GAS = {k: v for k, v in SCHEMA["gas"].items() if k != "oil_level_rel"}

# template -> (tables that differ from SCHEMA, valves)
TEMPLATES = {
    "twin_tube": ({}, VALVES),
    "mono_tube": ({"geometry": MONO_GEOMETRY, "gas": MONO_GAS}, VALVES_MONO),
}


def template_schema(template: str):
    """The table schemas and the valves of a network template."""
    extra, valves = TEMPLATES[template]
    return {**SCHEMA, **extra}, valves


def schema_entry(path: str):
    """``(unit, default, low, high, description)`` of a dotted key in any template, or None."""
    parts = path.split(".")
    if len(parts) == 3 and parts[0] == "valves":
        return VALVE_SCHEMA.get(parts[2])
    if len(parts) == 2:
        for t in TEMPLATES:
            sch, _ = template_schema(t)
            if parts[0] in sch and parts[1] in sch[parts[0]]:
                return sch[parts[0]][parts[1]]
    return None


VALVE_SCHEMA = {
    "area_gain": ("", 1.0, 1e-3, 100.0, "K_i: gain on the valve area (thesis 4.2)"),
    "channel_scale": ("", 1.0, 1e-3, 100.0, "ScaleAch_i: scaling of the channel area"),
    "channel_area_mm2": ("mm2", REQUIRED, 0.0, 5000.0, "area of the channels leading to the stack (0: none)"),
    "discharge_coefficient": ("", 0.7, 0.05, 1.0, "orifice discharge coefficient Cd"),
    "description": ("", "", None, None, "free text"),
}

# Integrators of the core (the scalar solver_method).
SOLVER_METHODS = {"ros23": 0, "rodas4": 1, "bdf": 2}

# Thesis calibration names (table 2) -> dotted key paths.
ALIASES = {
    "K1": "valves.piston_rebound.area_gain",
    "K2": "valves.piston_compression.area_gain",
    "K3": "valves.base_compression.area_gain",
    "K4": "valves.base_intake.area_gain",
    "ScaleAch1": "valves.piston_rebound.channel_scale",
    "ScaleAch2": "valves.piston_compression.channel_scale",
    "ScaleAch3": "valves.base_compression.channel_scale",
    "ScaleAch4": "valves.base_intake.channel_scale",
    "leakageGap": "leakage.gap_mm",
    "s_rel": "gas.oil_level_rel",
}


def _line_of(text: str, path: str):
    """Line number (1-based) of a dotted key in TOML text, best effort."""
    if not text:
        return None
    parts = [re.sub(r"\[\d+\]$", "", p) for p in path.split(".")]
    leaf = parts[-1]
    table = ".".join(parts[:-1])
    lines = text.splitlines()
    in_table = table == ""
    for i, line in enumerate(lines, 1):
        s = line.strip()
        m = re.match(r"^\[\[?\s*([^\]]+?)\s*\]\]?", s)
        if m:
            in_table = m.group(1) == table
            continue
        if in_table and re.match(rf"^{re.escape(leaf)}\s*=", s):
            return i
    for i, line in enumerate(lines, 1):
        if re.match(rf"^\s*{re.escape(leaf)}\s*=", line):
            return i
    return None


class Definition:
    """A validated damper definition: the raw tables plus where they came from.

    Parameters
    ----------
    data : dict
        Parsed TOML tables.
    file : str
        Path the data was read from (for messages).
    text : str
        Raw file text, used to report line numbers.
    """

    def __init__(self, data: dict, file: str = "<dict>", text: str = ""):
        self.data = data
        self.file = str(file)
        self.text = text
        self.validate()

    # ---- construction ---------------------------------------------------------
    @classmethod
    def load(cls, path, overrides=None) -> "Definition":
        """Read a definition file and apply ``KEY=VALUE`` overrides.

        Parameters
        ----------
        path : str or Path
            TOML definition file.
        overrides : dict or list of str, optional
            ``{"gas.preload_bar_gauge": 6.9}`` or ``["gas.preload_bar_gauge=6.9"]``.
            Thesis names (``K1``, ``s_rel``, ...) are accepted as aliases.

        Examples
        --------
        >>> from damperlab.definition import Definition, builtin
        >>> d = Definition.load(builtin("damper_a"), ["K1=1.1"])
        >>> d.get("valves.piston_rebound.area_gain")
        1.1
        """
        path = Path(path)
        if not path.is_file():
            raise DefinitionError(str(path), "<file>", None, "file not found")
        text = read_text(path, DefinitionError)
        data = parse_toml(text, path)
        self = cls.__new__(cls)
        self.data, self.file, self.text = data, str(path), text
        if overrides:
            self.apply(overrides, validate=False)
        self.validate()
        return self

    def copy(self) -> "Definition":
        new = Definition.__new__(Definition)
        new.data, new.file, new.text = copy.deepcopy(self.data), self.file, self.text
        return new

    # ---- access -----------------------------------------------------------------
    def error(self, key: str, value, reason: str) -> DefinitionError:
        line = _line_of(self.text, key)
        file = f"{self.file}:{line}" if line else self.file
        return DefinitionError(file, key, value, reason)

    @staticmethod
    def resolve(key: str) -> str:
        return ALIASES.get(key, key)

    def get(self, key: str, default=None):
        node = self.data
        for part in self.resolve(key).split("."):
            m = re.match(r"^(.*)\[(\d+)\]$", part)
            if m:
                node = node.get(m.group(1), [])
                idx = int(m.group(2))
                if idx >= len(node):
                    return default
                node = node[idx]
            elif isinstance(node, dict) and part in node:
                node = node[part]
            else:
                return default
        return node

    def set(self, key: str, value, validate=True):
        """Set a value by dotted key path (``valves.piston_rebound.stack.shims[0].thickness_mm``)."""
        path = self.resolve(key)
        parts = path.split(".")
        node = self.data
        for part in parts[:-1]:
            m = re.match(r"^(.*)\[(\d+)\]$", part)
            if m:
                lst = node.get(m.group(1))
                if not isinstance(lst, list) or int(m.group(2)) >= len(lst):
                    raise self.error(path, value, "no such list entry to override")
                node = lst[int(m.group(2))]
            else:
                if node is self.data and part in SCHEMA and part not in node:
                    node[part] = {}  # a known table the file leaves to its defaults
                if part not in node or not isinstance(node[part], dict):
                    raise self.error(path, value, f"no table {part!r} to override"
                                     + _suggest(part, node.keys() if isinstance(node, dict) else []))
                node = node[part]
        leaf = parts[-1]
        if re.match(r"^(.*)\[(\d+)\]$", leaf):
            raise self.error(path, value, "a list entry is a table; override one of its keys, e.g. "
                                          f"{path}.thickness_mm")
        old = node.get(leaf)
        if isinstance(old, (dict, list)) and not isinstance(value, type(old)):
            raise self.error(path, value, f"is a {'table' if isinstance(old, dict) else 'list'}; "
                                          "override one of its keys instead")
        if old is None and not self._known_leaf(path):
            raise self.error(path, value, "unknown key" + _suggest(leaf, node.keys()))
        node[leaf] = value
        if validate:
            self.validate()

    def _known_leaf(self, path):
        return schema_entry(path) is not None

    def apply(self, overrides, validate=True):
        """Apply overrides given as a dict or as ``KEY=VALUE`` strings."""
        if isinstance(overrides, dict):
            items = list(overrides.items())
        else:
            items = []
            for item in overrides:
                if "=" not in item:
                    raise DefinitionError(self.file, item, None, "an override must read KEY=VALUE")
                k, v = item.split("=", 1)
                items.append((k.strip(), _parse_value(v.strip())))
        for k, v in items:
            self.set(k, v, validate=False)
        if validate:
            self.validate()

    # ---- validation -------------------------------------------------------------
    def validate(self):
        """Check every table against the schema and the geometry for consistency."""
        d = self.data
        if not isinstance(d, dict):
            raise self.error("<root>", None, "a definition is a TOML table")
        template = d.get("damper", {}).get("template", "twin_tube") if isinstance(d.get("damper"), dict) \
            else "twin_tube"
        if not isinstance(template, str):
            raise self.error("damper.template", template, f"must be a string, one of {sorted(TEMPLATES)}")
        if template not in TEMPLATES:
            raise self.error("damper.template", template, "unknown network template" + _suggest(template, TEMPLATES))
        schemas, VALVES_T = template_schema(template)
        known = set(schemas) | {"valves"}
        for table in d:
            if table not in known:
                raise self.error(table, None, "unknown table" + _suggest(table, known))
        for table, schema in schemas.items():
            section = d.setdefault(table, {})
            if not isinstance(section, dict):
                raise self.error(table, section, "must be a table")
            _check_table(self, table, section, schema)
        valves = d.get("valves")
        if not isinstance(valves, dict):
            raise self.error("valves", valves, "the [valves.<name>] tables are missing")
        for name in valves:
            if name not in VALVES_T:
                raise self.error(f"valves.{name}", None, f"unknown valve for the {template} template"
                                 + _suggest(name, VALVES_T))
        for name in VALVES_T:
            if name not in valves:
                raise self.error(f"valves.{name}", None, "required valve is missing")
            v = valves[name]
            if not isinstance(v, dict):
                raise self.error(f"valves.{name}", v, "must be a table ([valves.<name>] with a [stack])")
            vs = {k: x for k, x in v.items() if k != "stack"}
            _check_table(self, f"valves.{name}", vs, VALVE_SCHEMA)
            v.update(vs)
            if "stack" not in v:
                raise self.error(f"valves.{name}.stack", None, "each valve needs a [stack] table")
        (self._check_geometry if template == "twin_tube" else self._check_mono_geometry)()
        if d["oil"]["viscosity_100degC_cSt"] >= d["oil"]["viscosity_40degC_cSt"]:
            raise self.error("oil.viscosity_100degC_cSt", d["oil"]["viscosity_100degC_cSt"],
                             "viscosity must fall with temperature (below the 40 degC value)")
        for key in ("method", "cosim_method"):
            if self.data["solver"][key] not in SOLVER_METHODS:
                raise self.error(f"solver.{key}", self.data["solver"][key],
                                 f"unknown integrator; choose one of {sorted(SOLVER_METHODS)}")
        return self

    def _check_rod_and_chambers(self, g, compression_reason):
        """The rod fits the bore, and neither chamber reaches zero volume within the stroke."""
        if g["rod_diameter_mm"] >= g["bore_diameter_mm"]:
            raise self.error("geometry.rod_diameter_mm", g["rod_diameter_mm"],
                             f"the rod must be thinner than the bore ({g['bore_diameter_mm']} mm)")
        half = g["stroke_mm"] / 2
        if g["rebound_chamber_length_mm"] + g["dead_volume_rebound_cm3"] * 1e3 / _annulus_mm2(g) <= half:
            raise self.error("geometry.rebound_chamber_length_mm", g["rebound_chamber_length_mm"],
                             f"the rebound chamber would reach zero or negative volume before full extension "
                             f"(half stroke {half} mm)")
        if g["compression_chamber_length_mm"] + g["dead_volume_compression_cm3"] * 1e3 / _bore_mm2(g) <= half:
            raise self.error("geometry.compression_chamber_length_mm", g["compression_chamber_length_mm"],
                             f"{compression_reason} (half stroke {half} mm)")

    def _check_geometry(self):
        g = self.data["geometry"]
        self._check_rod_and_chambers(g, "the compression chamber would reach zero or negative volume before "
                                        "full compression")
        if g["inner_tube_outer_diameter_mm"] <= g["bore_diameter_mm"]:
            raise self.error("geometry.inner_tube_outer_diameter_mm", g["inner_tube_outer_diameter_mm"],
                             f"the inner tube's outer diameter must exceed the bore ({g['bore_diameter_mm']} mm)")
        if g["reservoir_outer_diameter_mm"] <= g["inner_tube_outer_diameter_mm"]:
            raise self.error("geometry.reservoir_outer_diameter_mm", g["reservoir_outer_diameter_mm"],
                             "the outer tube must be wider than the inner tube: the reservoir volume would be "
                             "negative")
        half = g["stroke_mm"] / 2
        # the gas must not be squeezed out at full compression
        rod_vol_cm3 = 3.141592653589793 / 4 * g["rod_diameter_mm"] ** 2 * half * 1e-3
        res_cm3 = (3.141592653589793 / 4 * (g["reservoir_outer_diameter_mm"] ** 2
                                           - g["inner_tube_outer_diameter_mm"] ** 2)
                   * g["reservoir_length_mm"] * 1e-3 + g["dead_volume_reservoir_cm3"])
        gas_cm3 = (1 - self.data["gas"]["oil_level_rel"]) * res_cm3
        if gas_cm3 <= rod_vol_cm3:
            raise self.error("gas.oil_level_rel", self.data["gas"]["oil_level_rel"],
                             f"the gas volume at mid-stroke ({gas_cm3:.1f} cm3) is smaller than the rod volume "
                             f"entering on half a stroke ({rod_vol_cm3:.1f} cm3): the reservoir would overfill")

    def _check_mono_geometry(self):
        g = self.data["geometry"]
        self._check_rod_and_chambers(g, "the piston would reach the floating piston before full compression")
        half = g["stroke_mm"] / 2
        # the floating piston moves by the rod volume / bore area over half a stroke
        travel = half * (g["rod_diameter_mm"] / g["bore_diameter_mm"]) ** 2
        gas_len = g["gas_chamber_length_mm"] + g["dead_volume_gas_cm3"] * 1e3 / _bore_mm2(g)
        if gas_len <= travel:
            raise self.error("geometry.gas_chamber_length_mm", g["gas_chamber_length_mm"],
                             f"the floating piston travels {travel:.1f} mm over half a stroke: the gas chamber "
                             "would be squeezed to nothing")

    @property
    def template(self) -> str:
        return self.data["damper"]["template"]

    @property
    def valve_set(self) -> dict:
        """The valves of this definition's template: name -> (number, from, to, description)."""
        return TEMPLATES[self.template][1]

    @property
    def name(self) -> str:
        return self.data["damper"]["name"]


def _annulus_mm2(g):
    return 3.141592653589793 / 4 * (g["bore_diameter_mm"] ** 2 - g["rod_diameter_mm"] ** 2)


def _bore_mm2(g):
    return 3.141592653589793 / 4 * g["bore_diameter_mm"] ** 2


def _suggest(word, options) -> str:
    m = difflib.get_close_matches(str(word), [str(o) for o in options], n=1, cutoff=0.5)
    return f" (did you mean {m[0]!r}?)" if m else ""


def _parse_value(text: str):
    try:
        v = tomllib.loads(f"v = {text}")["v"]
    except (tomllib.TOMLDecodeError, RecursionError, ValueError):
        return text
    return text if _depth(v, MAX_NESTING) > MAX_NESTING else v


MAX_FILE_BYTES = 16 * 2**20   # definitions are a few kB; a larger file is not one
MAX_NESTING = 32              # tables and arrays nested deeper than this are not a definition


def read_text(path, error=DefinitionError) -> str:
    """The text of a UTF-8 definition file, or a :class:`DefinitionError` naming the file and why not."""
    path = Path(path)
    try:
        if path.stat().st_size > MAX_FILE_BYTES:
            raise error(str(path), "<file>", None, f"larger than {MAX_FILE_BYTES // 2**20} MiB; not a definition")
        raw = path.read_bytes()
    except OSError as exc:
        raise error(str(path), "<file>", None, f"cannot read: {exc.strerror or exc}") from None
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw[:exc.start].count(b"\n") + 1
        raise error(f"{path}:{line}", "<file>", None,
                    f"not UTF-8 text (byte 0x{raw[exc.start]:02x} at offset {exc.start}); save the file as "
                    "UTF-8") from None


def _depth(node, limit, depth=0) -> int:
    """Nesting depth of parsed TOML (iterative, so it never recurses past ``limit``)."""
    stack = [(node, depth)]
    deepest = 0
    while stack:
        n, d = stack.pop()
        deepest = max(deepest, d)
        if deepest > limit:
            return deepest
        if isinstance(n, dict):
            stack.extend((v, d + 1) for v in n.values())
        elif isinstance(n, list):
            stack.extend((v, d + 1) for v in n)
    return deepest


def parse_toml(text: str, path) -> dict:
    """Parse TOML text; any failure (syntax, nesting, huge numbers) is a :class:`DefinitionError`."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise DefinitionError(str(path), "<toml>", None, f"not valid TOML: {exc}") from None
    except RecursionError:
        raise DefinitionError(str(path), "<toml>", None, "tables or arrays nested too deeply") from None
    except (ValueError, OverflowError) as exc:  # e.g. an integer past Python's digit limit
        raise DefinitionError(str(path), "<toml>", None, f"not valid TOML: {exc}") from None
    if _depth(data, MAX_NESTING) > MAX_NESTING:
        raise DefinitionError(str(path), "<toml>", None,
                              f"tables or arrays nested deeper than {MAX_NESTING} levels")
    return data


def _check_table(defn: Definition, prefix: str, section: dict, schema: dict):
    for key in list(section):
        if key not in schema:
            raise defn.error(f"{prefix}.{key}", section[key], "unknown key" + _suggest(key, schema))
    for key, (unit, default, lo, hi, desc) in schema.items():
        path = f"{prefix}.{key}"
        if key not in section:
            if default is REQUIRED:
                raise defn.error(path, None, f"missing required key ({desc}, {unit or 'dimensionless'})")
            section[key] = default
            continue
        value = section[key]
        if isinstance(default, str) or (default is REQUIRED and lo is None):
            if not isinstance(value, str):
                raise defn.error(path, value, "must be a string")
            continue
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise defn.error(path, value, f"must be a number in {unit or 'dimensionless units'}")
        try:
            value = float(value)
        except OverflowError:
            raise defn.error(path, value, f"too large for a float, outside the physical range [{lo}, {hi}] "
                                          f"{unit}") from None
        if value != value:
            raise defn.error(path, value, "is NaN")
        if lo is not None and value < lo:
            raise defn.error(path, value, f"below the physical range [{lo}, {hi}] {unit} ({desc})")
        if hi is not None and value > hi:
            raise defn.error(path, value, f"above the physical range [{lo}, {hi}] {unit} ({desc})")
        section[key] = value


def builtin(name: str) -> Path:
    """Path of a built-in definition shipped in the package (``damper_a``, ``damper_b``, ...)."""
    pkg = Path(__file__).resolve().parent
    here = pkg / "dampers"
    if not here.is_dir():  # a source tree: <repo>/src/damperlab -> <repo>/dampers
        here = pkg.parent.parent / "dampers"
    p = here / f"{name}.toml"
    if not p.is_file():
        avail = sorted(x.stem for x in here.glob("*.toml"))
        raise DefinitionError(str(p), "<file>", name, f"no built-in damper of that name; available: {avail}")
    return p


def resolve_path(path_or_name) -> Path:
    """A file path, or the name of a built-in damper."""
    p = Path(path_or_name)
    if p.is_file():
        return p
    if p.suffix == "" and not p.parent.parts:
        return builtin(str(path_or_name))
    return p
