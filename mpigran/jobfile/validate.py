"""Check a parsed job against the schema and resolve it to SI with defaults.

Pure Python (stdlib only): the CLI validates on every MPI rank before any
heavy import, so every rank reaches the same verdict without communicating.
Every failure is a ``JobError`` naming the file, section, key and problem.
"""
import difflib
import math
import os

from ..integrators import DEPRECATED as DEPRECATED_INTEGRATORS
from ..materials.presets import PRESETS, PER_KPA_KEYS, DEGREE_KEYS
from .schema import (DERIVED, REQUIRED, LIST_SECTIONS, MATERIAL_BY_MODEL, MATERIAL_COMMON,
                     MATERIAL_ELASTIC, MATERIAL_GRANULAR, SCENE_COMMON, SCENE_KEYS,
                     SECTION_ORDER, SECTIONS, SHAPE_KEYS)

PA_PER_KPA = 1e3   # 1/kPa -> 1/Pa: divide by 1e3 (docs/method.md §1; exact for decimal inputs, unlike * 1e-3)
# Particle spacings per axis: beyond this, lattice counts and the id arithmetic lose meaning
# long before memory runs out (the particle count itself is checked against memory at run).
MAX_CELLS_PER_AXIS = 1e9
# collapse: floor_length >= this x pile_width, so the floor reaches past the gate by at least
# half the pile (the rule scenes/collapse.py applied; the committed jobs use 3 x, since the
# run-out (L - L0)/L0 is ~0.7, docs/method/scenes.md §4)
FLOOR_OVER_PILE = 1.5
DIM3_ONLY = ("axisymmetric_collapse",)     # scene kinds without a 2-D form


class JobError(Exception):
    """Invalid job file: the message names file, key and problem."""


_TOML_TYPE = {bool: "boolean", int: "integer", float: "float", str: "string",
              list: "array", dict: "table"}


def _number(x):
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _toml_type(v):
    return _TOML_TYPE.get(type(v), type(v).__name__)


def _suggest(word, options, brackets=False):
    # cutoff 0.5 so that two-letter keys still match (c5 -> c4); ties go to the last option
    close = difflib.get_close_matches(word, list(options), n=1, cutoff=0.5)
    if not close:
        return ""
    return f" (did you mean [{close[0]}]?)" if brackets else f" (did you mean '{close[0]}'?)"


def parse_range(text):
    """'(1, 3]' -> (lo, hi, lo_closed, hi_closed); '' -> None."""
    if not text:
        return None
    lo, hi = text[1:-1].split(",")
    return float(lo), float(hi), text[0] == "[", text[-1] == "]"


def in_range(value, text):
    r = parse_range(text)
    if r is None:
        return True
    lo, hi, lo_closed, hi_closed = r
    above = value >= lo if lo_closed else value > lo
    below = value <= hi if hi_closed else value < hi
    return above and below


class Checker:
    """Validates sections of one job; ``name`` prefixes every message."""

    def __init__(self, name):
        self.name = name
        self.warnings = []

    def fail(self, section, key, problem):
        head = section if section.startswith("[[") else f"[{section}]"     # '[[walls]] 2': an array item
        where = head if key is None else f"{head} key '{key}'"
        raise JobError(f"{self.name}: {where}: {problem}")

    def value(self, section, key, spec, v):
        """Type-, range- and choice-check one given value; returns it (floats as float)."""
        t = spec.type
        if t == "float":
            ok = isinstance(v, (int, float)) and not isinstance(v, bool)
            if ok:
                v = float(v)
                if not math.isfinite(v):
                    self.fail(section, key, f"{v!r} is not allowed: every float must be finite")
        elif t == "int":
            ok = isinstance(v, int) and not isinstance(v, bool)
        elif t == "bool":
            ok = isinstance(v, bool)
        elif t == "str":
            ok = isinstance(v, str)
        elif t == "list[str]":
            ok = isinstance(v, list) and all(isinstance(s, str) for s in v)
        elif t == "list[float]":
            ok = isinstance(v, list) and len(v) > 0 and all(_number(x) for x in v)
            if ok:
                v = [float(x) for x in v]
                if not all(math.isfinite(x) for x in v):
                    self.fail(section, key, f"{v!r}: every float must be finite")
        elif t == "coords":
            ok = (isinstance(v, list) and len(v) > 0 and all(isinstance(r, list) and len(r) > 0 for r in v)
                  and all(_number(x) for r in v for x in r) and len({len(r) for r in v}) == 1)
            if ok:
                v = [[float(x) for x in r] for r in v]
                if not all(math.isfinite(x) for r in v for x in r):
                    self.fail(section, key, f"{v!r}: every float must be finite")
        else:  # a schema bug, not a user error
            raise AssertionError(f"schema type {t!r} of [{section}] {key}")
        if not ok:
            unit = f" ({spec.unit})" if spec.unit else ""
            self.fail(section, key, f"wrong type: expected {t}{unit}, got {_toml_type(v)} {v!r}")
        if spec.range and not in_range(v, spec.range):
            self.fail(section, key, f"{v!r} out of range {spec.range}")
        if spec.choices:
            items = v if t == "list[str]" else [v]
            for item in items:
                if item not in spec.choices:
                    self.fail(section, key, f"{item!r} is not one of {', '.join(map(repr, spec.choices))}"
                              + (_suggest(item, spec.choices) if isinstance(item, str) else ""))
            if t == "list[str]" and len(set(v)) != len(v):
                self.fail(section, key, f"duplicate entries in {v!r}")
        return list(v) if t in ("list[str]", "list[float]") else v

    def unknown(self, section, key, table, hint=""):
        self.fail(section, key, "unknown key" + (hint or _suggest(key, table)))

    def section(self, section, given, table, base=None, missing_hint=""):
        """Check ``given`` against ``table``; fill from ``base`` (preset) then defaults.

        Returns a dict of every key of ``table``: REQUIRED keys must be given
        (or come from ``base``); DERIVED keys are left as DERIVED for the caller.
        """
        out = {}
        for key, spec in table.items():
            if key in given:
                out[key] = self.value(section, key, spec, given[key])
            elif base is not None and key in base:
                out[key] = self.value(section, key, spec, base[key])
            elif spec.default is REQUIRED:
                self.fail(section, key, "missing required key" + missing_hint)
            elif isinstance(spec.default, list):
                out[key] = list(spec.default)
            else:
                out[key] = spec.default
        return out


def _as_table(chk, d, section):
    v = d.get(section, {})
    if not isinstance(v, dict):
        chk.fail(section, None, f"must be a table [{section}], got {_toml_type(v)} {v!r}")
    return v


def _check_top(chk, d):
    for key, v in d.items():
        if key in SECTION_ORDER or key == "_source":
            continue
        if key in LIST_SECTIONS:
            if not (isinstance(v, list) and all(isinstance(x, dict) for x in v)):
                raise JobError(f"{chk.name}: [[{key}]] must be an array of tables ([[{key}]] headers), "
                               f"got {_toml_type(v)}")
            continue
        if isinstance(v, dict):
            raise JobError(f"{chk.name}: unknown section [{key}]"
                           + _suggest(key, SECTION_ORDER, brackets=True))
        owners = [s for s in SECTION_ORDER if key in _all_keys(s)]
        where = f" (it belongs in [{owners[0]}])" if owners else ""
        raise JobError(f"{chk.name}: top-level key '{key}' is outside any section{where}")


def _all_keys(section):
    if section == "scene":
        keys = set(SCENE_COMMON)
        for t in SCENE_KEYS.values():
            keys |= set(t)
        return keys
    if section == "material":
        return set(MATERIAL_COMMON) | set(MATERIAL_GRANULAR) | set(MATERIAL_ELASTIC)
    return set(SECTIONS[section])


def _scene(chk, d):
    given = _as_table(chk, d, "scene")
    if "kind" not in given:
        chk.fail("scene", "kind", "missing required key")
    kind = chk.value("scene", "kind", SCENE_COMMON["kind"], given["kind"])
    table = {**SCENE_COMMON, **SCENE_KEYS[kind]}
    for key in given:
        if key not in table:
            owners = [k for k, t in SCENE_KEYS.items() if key in t]
            hint = (f" for scene kind '{kind}' (it is a key of {', '.join(owners)})"
                    if owners else "")
            chk.unknown("scene", key, table, hint)
    sc = chk.section("scene", given, table)
    if sc["dim"] == 2:
        if kind in DIM3_ONLY:
            chk.fail("scene", "dim", f"kind '{kind}' is a 3-D scene: set dim = 3")
        for key, spec in table.items():
            if spec.dim3:
                if key in given:
                    chk.fail("scene", key, "applies to dim = 3 only (a 2-D job is plane strain in x-z)")
                sc[key] = None
    return sc


def _lists(chk, d, sc):
    """[[walls]], [[fill]], [[sinks]]: each item checked like a section, named '[[walls]] 2'."""
    out = {}
    geometry = sc["kind"] == "geometry"
    for name, table in LIST_SECTIONS.items():
        items = d.get(name, [])
        if items and not geometry:
            raise JobError(f"{chk.name}: [[{name}]]: only a job of [scene] kind = \"geometry\" takes "
                           f"[[{name}]] tables (this one is '{sc['kind']}')")
        if not geometry:
            continue
        resolved = []
        for i, item in enumerate(items, 1):
            where = f"[[{name}]] {i}"
            for key in item:
                if key not in table:
                    chk.unknown(where, key, table)
            it = chk.section(where, item, table)
            shapes = [k for k in SHAPE_KEYS + ("below",) if k in table and it.get(k) is not None]
            if len(shapes) != 1:
                chk.fail(where, None, f"needs exactly one shape key of {', '.join(k for k in SHAPE_KEYS + ('below',) if k in table)}"
                                      f" (got {', '.join(shapes) or 'none'})")
            resolved.append(it)
        names = [it["name"] for it in resolved]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup and name == "walls":
            raise JobError(f"{chk.name}: [[walls]]: the name {dup[0]!r} is used twice")
        out[name] = resolved
    if geometry and not out["fill"]:
        raise JobError(f"{chk.name}: [[fill]]: a geometry job needs at least one [[fill]] region of granular particles")
    return out


def _material(chk, d):
    given = _as_table(chk, d, "material")
    every = {**MATERIAL_COMMON, **MATERIAL_GRANULAR, **MATERIAL_ELASTIC}
    for key in given:
        if key not in every:
            chk.unknown("material", key, every)
    common = chk.section("material", given, MATERIAL_COMMON)
    preset = common["preset"]
    base = dict(PRESETS.get(preset, {}))
    model = common["model"]
    if model is DERIVED:   # a preset decides; without one, elastic-only keys imply elastic
        if preset is not None:
            elastic = preset == "elastic"
        else:
            elastic = any(k in given for k in MATERIAL_ELASTIC)
        model = "elastic" if elastic else "hypoplastic_bagnold"
    if (preset == "elastic") != (model == "elastic") and preset is not None:
        chk.fail("material", "model", f"model '{model}' contradicts preset '{preset}'")
    table = MATERIAL_BY_MODEL[model]
    for key in given:
        if key not in table and key not in MATERIAL_COMMON:
            chk.fail("material", key, f"key does not apply to model '{model}'")
    out = {"preset": preset, "model": model}
    hint = "" if preset is not None or model == "elastic" else " (give it, or a preset)"
    out.update(chk.section("material", given, table, base={k: v for k, v in base.items() if k in table},
                           missing_hint=hint))
    return out


def _consistency(chk, job):
    sc, mat, out, tm = job["scene"], job["material"], job["output"], job["time"]
    dx, h = sc["dx"], sc["h_over_dx"] * sc["dx"]
    table = SCENE_KEYS[sc["kind"]]
    for key, spec in table.items():
        if sc[key] is None or spec.type != "float":    # a 3-D key of a 2-D job; a point list
            continue
        if spec.unit == "m" and spec.range.startswith("(") and sc[key] < dx:
            chk.fail("scene", key, f"geometry smaller than one particle: {sc[key]:g} m < dx = {dx:g} m")
        if spec.unit == "m" and sc[key] / dx > MAX_CELLS_PER_AXIS:
            chk.fail("scene", key, f"{sc[key]:g} m is {sc[key] / dx:.3g} particle spacings dx = {dx:g} m: "
                                   f"at most {MAX_CELLS_PER_AXIS:g} per axis")
        if spec.periodic and sc[key] < 4.0 * h:
            chk.fail("scene", key, f"periodic length {sc[key]:g} m shorter than two kernel "
                                   f"support radii 2*(2h) = {4.0 * h:.6g} m (h = h_over_dx*dx)")
    if "wall_layers" in table and sc["wall_layers"] * dx < 2.0 * h:
        chk.fail("scene", "wall_layers", f"{sc['wall_layers']} layers * dx = {sc['wall_layers'] * dx:.6g} m "
                                         f"thinner than the kernel support 2h = {2.0 * h:.6g} m (docs/walls.md §1)")
    if sc["kind"] == "collapse" and sc["side_walls"] == "periodic" and sc["channel_width"] < 4.0 * h:
        chk.fail("scene", "channel_width", f"periodic length {sc['channel_width']:g} m shorter than two kernel "
                                           f"support radii 2*(2h) = {4.0 * h:.6g} m (h = h_over_dx*dx)")
    if sc["kind"] == "axisymmetric_collapse" and sc["floor_radius"] < 1.5 * sc["radius"]:
        chk.fail("scene", "floor_radius", f"{sc['floor_radius']!r} m shorter than 1.5 x radius = "
                                          f"{1.5 * sc['radius']:g} m")
    if sc["kind"] == "collapse" and sc["floor_length"] < FLOOR_OVER_PILE * sc["pile_width"]:
        chk.fail("scene", "floor_length", f"{sc['floor_length']!r} m shorter than {FLOOR_OVER_PILE:g} x "
                                          f"pile_width = {FLOOR_OVER_PILE * sc['pile_width']:g} m")
    if mat["model"] == "hypoplastic_bagnold":
        if mat["e0"] < mat["e_min"]:
            chk.fail("material", "e0", f"e0 = {mat['e0']!r} below e_min = {mat['e_min']!r}")
        if mat["e0"] > mat["e_max"]:
            chk.fail("material", "e0", f"e0 = {mat['e0']!r} above e_max = {mat['e_max']!r}")
        if mat["intergranular_strain"] and mat["igs_m_R"] < mat["igs_m_T"]:
            chk.fail("material", "igs_m_R", f"igs_m_R = {mat['igs_m_R']!r} below igs_m_T = {mat['igs_m_T']!r}: "
                                            "a reversal must be at least as stiff as a 90 deg turn")
        if mat.get("igs_damping", 0.0) > 0.0 and not mat["intergranular_strain"]:
            chk.fail("material", "igs_damping", f"{mat['igs_damping']!r} s needs intergranular_strain = true "
                                                "(it acts inside the intergranular strain's elastic range)")
        if mat["tension_cutoff"] == "rankine" and mat.get("phi_deg") is None:
            chk.fail("material", "tension_cutoff", '"rankine" needs the friction angle [material] phi_deg '
                                                   "(K_a = (1 - sin phi) / (1 + sin phi))")
        if 3.0 * mat["p_seed"] <= mat["p_tol"]:
            chk.fail("material", "p_seed", f"3*p_seed = {3.0 * mat['p_seed']:.6g} Pa <= p_tol = "
                                           f"{mat['p_tol']:g} Pa: the seed would be cut again (docs/method/constitutive_model.md §6.2)")
    rho = mat["rho"] if mat["model"] == "elastic" else mat["rho_s"] / (1.0 + mat["e0"])
    size = max([sc[k] for k, spec in table.items() if spec.unit == "m" and spec.type == "float" and sc[k] is not None]
               + [b - a for a, b in zip(sc.get("domain_lo") or [], sc.get("domain_hi") or [])] + [dx])
    stress = rho * sc["g"] * size
    if not math.isfinite(stress * stress):   # the constitutive law squares the stress (tr T^2)
        chk.fail("scene", "g", f"{sc['g']:g} m/s^2: the gravity stress rho g L = {rho:g} kg/m^3 x "
                               f"{sc['g']:g} m/s^2 x {size:g} m = {stress:.3g} Pa overflows when squared")
    if not math.isfinite(tm["t_end"] + 2.0 * out["interval"]):   # the run adds intervals past t_end
        chk.fail("output", "interval", f"{out['interval']:g} s overflows the output schedule (t_end + 2 x interval)")
    if out["interval"] > tm["t_end"]:
        chk.warnings.append(f"{chk.name}: [output] key 'interval': {out['interval']!r} s > t_end = "
                            f"{tm['t_end']!r} s: only the initial and final states are written")
    old = job["numerics"]["integrator"]
    if old in DEPRECATED_INTEGRATORS:
        chk.warnings.append(f"{chk.name}: [numerics] key 'integrator': {old!r} is the deprecated name of "
                            f"{DEPRECATED_INTEGRATORS[old]!r}: write integrator = \"{DEPRECATED_INTEGRATORS[old]}\"")


def _derive(chk, job, stem):
    sc, mat, out = job["scene"], job["material"], job["output"]
    sc["h"] = sc["h_over_dx"] * sc["dx"]   # smoothing length, m
    if sc.get("span", None) is DERIVED:    # 3-D: the shortest periodic span the halo allows
        sc["span"] = shortest_periodic_length(sc["dx"], sc["h_over_dx"])
    if "theta_deg" in sc:
        sc["theta"] = math.radians(sc["theta_deg"])
    if mat["model"] == "hypoplastic_bagnold":
        for key in PER_KPA_KEYS:
            mat[key] = mat[key] / PA_PER_KPA
        for key in DEGREE_KEYS:
            rad = key[:-len("_deg")]
            mat[rad] = None if mat[key] is None else math.radians(mat[key])
    if sc.get("K0", None) is DERIVED:
        if mat.get("phi") is None:
            chk.fail("scene", "K0", "omitted, and 1 - sin(phi) needs [material] phi_deg")
        sc["K0"] = 1.0 - math.sin(mat["phi"])
    if out["path"] is DERIVED:
        out["path"] = os.path.join("runs", stem)
    elif not out["path"].strip():
        chk.fail("output", "path", "empty: name the run folder (omit the key for runs/<job name>)")
    out["path"] = os.path.abspath(out["path"])
    if out["interval"] is DERIVED:
        out["interval"] = job["time"]["t_end"] / 20.0


def _derive_lists(chk, job, lists):
    """Defaults that depend on other sections: a wall's layers, a fill's K0; geometry checks."""
    sc, mat = job["scene"], job["material"]
    dim, h = sc["dim"], sc["h"]
    for key in ("domain_lo", "domain_hi"):
        if len(sc[key]) != dim:
            chk.fail("scene", key, f"{sc[key]!r} has {len(sc[key])} coordinates, the scene has dim = {dim}")
    lo, hi = sc["domain_lo"], sc["domain_hi"]
    axes = ("x", "z") if dim == 2 else ("x", "y", "z")
    for a in range(dim):
        if hi[a] <= lo[a]:
            chk.fail("scene", "domain_hi", f"{hi!r} is not above domain_lo = {lo!r} along {axes[a]}")
    for ax in sc["periodic"]:
        if ax not in axes:
            chk.fail("scene", "periodic", f"axis {ax!r} does not exist in a {dim}-D scene")
        a = axes.index(ax)
        if hi[a] - lo[a] < 4.0 * h:
            chk.fail("scene", "periodic", f"periodic length along {ax} {hi[a] - lo[a]:g} m shorter than two "
                                          f"kernel support radii 2*(2h) = {4.0 * h:.6g} m")
    for i, w in enumerate(lists["walls"], 1):
        where = f"[[walls]] {i}"
        if w["layers"] is None:    # a mesh is the wall's solid as given (no shell: docs/geometry.md)
            w["layers"] = 0 if w["mesh_file"] is not None else sc["wall_layers"]
        if w["layers"] and w["layers"] * sc["dx"] < 2.0 * h:
            chk.fail(where, "layers", f"{w['layers']} layers * dx = {w['layers'] * sc['dx']:.6g} m thinner than "
                                      f"the kernel support 2h = {2.0 * h:.6g} m (docs/walls.md §1)")
        need = {"translate": ("velocity",), "rotate": ("center",), "table": ("table",)}.get(w["motion"], ())
        for k in need:
            if w[k] is None:
                chk.fail(where, k, f"missing: motion = {w['motion']!r} needs it")
        for k in ("velocity", "center"):
            if w[k] is not None and len(w[k]) != dim:
                chk.fail(where, k, f"{w[k]!r} has {len(w[k])} coordinates, the scene has dim = {dim}")
    for i, f in enumerate(lists["fill"], 1):
        if f["K0"] is DERIVED:
            if mat.get("phi") is None:
                chk.fail(f"[[fill]] {i}", "K0", "omitted, and 1 - sin(phi) needs [material] phi_deg")
            f["K0"] = 1.0 - math.sin(mat["phi"])
    for group in ("walls", "fill", "sinks"):
        for i, it in enumerate(lists[group], 1):
            if it.get("box") is not None and (len(it["box"]) != 2 or len(it["box"][0]) != dim):
                chk.fail(f"[[{group}]] {i}", "box", f"{it['box']!r}: two corners of {dim} coordinates")
            if it.get("polygon") is not None and dim == 2 and len(it["polygon"][0]) != 2:
                chk.fail(f"[[{group}]] {i}", "polygon", "vertices [x, z] of 2 coordinates")
    for i, sk in enumerate(lists["sinks"], 1):
        where = f"[[sinks]] {i}"
        if sk["symmetry_planes"] and sk["orifice"] is None:
            chk.fail(where, "symmetry_planes", "needs an 'orifice' line (from the symmetry plane across the opening)")
        if sk["symmetry_planes"] > dim - 1:
            chk.fail(where, "symmetry_planes", f"{sk['symmetry_planes']}: at most {dim - 1} in {dim}-D")
        w = sk["rate_window"]
        if w is not None and not (len(w) == 2 and 0.0 <= w[0] < w[1]):
            chk.fail(where, "rate_window", f"{w!r}: two times [t_a, t_b] with 0 <= t_a < t_b (s)")


def shortest_periodic_length(dx, h_over_dx):
    """The shortest periodic length the halo allows: the whole number of dx at or above 4h
    (two kernel support radii; a layer's omitted `span`, the validation's narrowest channel)."""
    return math.ceil(4.0 * h_over_dx - 1e-9) * dx


def resolve(d, name, stem):
    """Validated, resolved (SI, defaults filled) copy of the parsed job ``d``."""
    chk = Checker(name)
    if not isinstance(d, dict):
        raise JobError(f"{name}: a job must be a table of sections, got {_toml_type(d)}")
    _check_top(chk, d)
    job = {"scene": _scene(chk, d), "material": _material(chk, d)}
    lists = _lists(chk, d, job["scene"])
    for section, table in SECTIONS.items():
        given = _as_table(chk, d, section)
        for key in given:
            if key not in table:
                chk.unknown(section, key, table)
        job[section] = chk.section(section, given, table)
    # Interval check needs t_end; resolve derived output keys first.
    _derive(chk, job, stem)
    _consistency(chk, job)
    if job["numerics"]["wall_stick_stiffness"] > 0.0 and not _frictional_walls(job, lists):
        chk.fail("numerics", "wall_stick_stiffness",
                 f"{job['numerics']['wall_stick_stiffness']!r} needs a Coulomb wall: [scene] floor_friction "
                 "(collapse, axisymmetric_collapse) or a [[walls]] friction (geometry); the spring acts where such a wall sticks "
                 "(docs/walls.md §3.6)")
    job = {s: job[s] for s in SECTION_ORDER}
    if lists:
        _derive_lists(chk, job, lists)
        job.update(lists)
    for s, table in job.items():   # every DERIVED key must have been resolved above
        for t in (table if isinstance(table, list) else [table]):
            assert not any(v is DERIVED for v in t.values()), f"unresolved derived key in [{s}]"
    job["_warnings"] = chk.warnings
    return job


def _frictional_walls(job, lists):
    """True if the job declares a wall with a finite Coulomb coefficient."""
    if job["scene"].get("floor_friction") is not None:      # a built-in scene's floor
        return True
    return any(w.get("friction") is not None for w in (lists or {}).get("walls") or [])
