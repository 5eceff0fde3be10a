"""Job-file schema: every key of every section, as data (no logic).

Each key is a ``Key(type, default, unit, range, choices, help, periodic)``:

- ``type``: "float" (TOML int accepted), "int", "bool", "str", "list[str]",
  "list[float]" (a vector, e.g. a point), "coords" (a list of points: vertices, a box's corners,
  a time table's rows).
- ``default``: a value; ``REQUIRED`` (must be given, by the job or a
  material preset); ``DERIVED`` (computed from other keys at resolution,
  rule in ``help``); ``None`` (optional, stays unset when omitted).
- ``unit``: unit as written in the job file (p3, q3 in 1/kPa and *_deg in
  degrees are converted to SI when the job is resolved, docs/method.md §1).
- ``range``: interval in math notation, e.g. "(1, 3]", "[0, inf)"; "" = any.
- ``choices``: allowed values (for list[str]: allowed elements).
- ``periodic``: the key is the length of a periodic box axis, so it must be
  at least two kernel support radii, 2 * (2 h) (docs/method/kernel_and_operators.md §1), or a
  particle would meet its own periodic image twice.

[scene].kind selects one extra table SCENE_KEYS[kind], validated in the
same [scene] section as SCENE_COMMON. [material] keys split by model.
``mpigran.jobfile.markdown.schema_markdown()`` renders this as docs/jobfile.md.
"""
from typing import NamedTuple

from ..integrators import DEPRECATED as _OLD_INTEGRATORS, SCHEMES as _INTEGRATORS
from ..materials.presets import MATERIAL_DEFAULTS as _MD


class _Marker:
    def __init__(self, name):
        self.name = name

    def __repr__(self):
        return self.name


REQUIRED = _Marker("REQUIRED")
DERIVED = _Marker("DERIVED")


class Key(NamedTuple):
    type: str
    default: object
    unit: str = ""
    range: str = ""
    choices: tuple = ()
    help: str = ""
    periodic: bool = False
    dim3: bool = False        # a 3-D key: refused in a 2-D job, None there after resolution


SCENE_KINDS = ("elastic_pulse", "simple_shear", "annular_shear", "incline",
               "collapse", "drum", "column", "axisymmetric_collapse", "geometry")

_WALLS = Key("int", 4, "", "[1, inf)", help="layers of wall (dummy) particles; "
             "must be at least 2h thick (walls.md §1)")
_SPAN = Key("float", DERIVED, "m", "(0, inf)", periodic=True, dim3=True,
            help="3-D: extent along y, periodic; omitted: the shortest whole number of dx >= 4h")

SCENE_COMMON = {
    "kind": Key("str", REQUIRED, choices=SCENE_KINDS, help="which scene to build"),
    "dim": Key("int", 2, choices=(2, 3), help="2 = plane strain in x-z, 3 = 3-D"),
    "dx": Key("float", REQUIRED, "m", "(0, inf)", help="initial particle spacing"),
    "h_over_dx": Key("float", 1.3, "", "(1, 3]", help="smoothing length h / dx "
                     "(kernel support radius 2h, method/kernel_and_operators.md §1)"),
    "g": Key("float", 9.81, "m/s^2", "[0, inf)", help="gravity magnitude"),
}

SCENE_KEYS = {
    "elastic_pulse": {
        "length": Key("float", 1.0, "m", "(0, inf)", help="bar length along x"),
        "width": Key("float", 0.04, "m", "(0, inf)", periodic=True,
                     help="cross-section size along the other axes"),
        "amplitude": Key("float", 1e-3, "m/s", "[0, inf)", help="pulse velocity amplitude"),
        "pulse_width": Key("float", 0.1, "m", "(0, inf)", help="spatial width of the pulse"),
    },
    "simple_shear": {
        "size": Key("float", 0.1, "m", "(0, inf)", periodic=True,
                    help="side of the square sample, periodic along x (method/scenes.md §1)"),
        "shear_rate": Key("float", 0.01, "1/s", help="imposed L_xz: v_x = shear_rate * z"),
        "p0": Key("float", 1e5, "Pa", "(0, inf)", help="initial mean pressure"),
        "K0": Key("float", 1.0, "", "(0, 2]", help="initial horizontal/vertical stress ratio"),
    },
    "annular_shear": {
        "size": Key("float", 0.1, "m", "(0, inf)", periodic=True,
                    help="side of the square sample, periodic along x (method/scenes.md §2)"),
        "p0": Key("float", 500.0, "Pa", "(0, inf)", help="initial mean pressure"),
        "K0": Key("float", 1.0, "", "(0, 2]", help="initial horizontal/vertical stress ratio"),
        "j0": Key("float", 10.0, "1/s", "[0, inf)", help="hold rate: v_x = 2 j(t) z"),
        "t_hold": Key("float", 0.5, "s", "[0, inf)", help="time at j0"),
        "j1": Key("float", 500.0, "1/s", "[0, inf)", help="rate at the end of the ramp"),
        "t_ramp": Key("float", 20.0, "s", "[0, inf)", help="duration of the linear ramp j0 -> j1"),
    },
    "incline": {
        "height": Key("float", 0.03, "m", "(0, inf)", help="layer height H (method/scenes.md §3)"),
        "length": Key("float", 0.03, "m", "(0, inf)", periodic=True,
                      help="length along the slope"),
        "theta_deg": Key("float", REQUIRED, "deg", "[0, 90)",
                         help="slope angle (gravity tilted by theta; resolved also as theta in rad)"),
        "K0": Key("float", 0.5, "", "(0, 2]", help="geostatic initial stress ratio"),
        "wall_layers": _WALLS,
        "span": _SPAN,
    },
    "collapse": {
        "pile_width": Key("float", 0.2, "m", "(0, inf)", help="initial pile width (method/scenes.md §4)"),
        "pile_height": Key("float", 0.1, "m", "(0, inf)", help="initial pile height"),
        "floor_length": Key("float", 0.6, "m", "(0, inf)", help="floor length (>= 1.5 x pile_width)"),
        "settle_time": Key("float", 0.1, "s", "[0, inf)", help="settling time before release"),
        "K0": Key("float", DERIVED, "", "(0, 2]",
                  help="geostatic stress ratio; omitted: 1 - sin(phi) from [material] phi_deg"),
        "wall_layers": _WALLS,
        "channel_width": Key("float", 0.05, "m", "(0, inf)", dim3=True,
                             help="3-D: channel width along y (method/scenes.md §9)"),
        "side_walls": Key("str", "periodic", choices=("periodic", "walls"), dim3=True,
                          help="3-D: the channel's sides: periodic (plane strain) or no-slip walls"),
        "floor_friction": Key("float", None, "", "[0, inf)",
                              help="Coulomb friction coefficient of the floor (docs/walls.md §3); "
                                   "omitted: the no-slip dummy wall"),
    },
    "drum": {
        "radius": Key("float", 0.144, "m", "(0, inf)", help="drum inner radius"),
        "fill": Key("float", 0.5, "", "(0, 1)", help="filled fraction of the drum"),
        "omega": Key("float", 1.0, "1/s", help="angular velocity of the drum (rad/s)"),
        "settle_time": Key("float", 0.1, "s", "[0, inf)", help="settling time before rotation"),
        "ramp_time": Key("float", 0.0, "s", "[0, inf)", help="time to ramp omega up from 0"),
        "wall_layers": _WALLS,
        "span": _SPAN,
    },
    "column": {
        "height": Key("float", 0.1, "m", "(0, inf)", help="column height"),
        "width": Key("float", 0.05, "m", "(0, inf)", periodic=True, help="column width, periodic along x"),
        "K0": Key("float", 0.5, "", "(0, 2]", help="geostatic initial stress ratio"),
        "drop_height": Key("float", 0.0, "m", "[0, inf)",
                           help="gap below the block at t = 0 (> 0: a stress-free block dropped onto the floor)"),
        "wall_layers": _WALLS,
        "span": _SPAN,
    },
    "axisymmetric_collapse": {
        "radius": Key("float", 0.05, "m", "(0, inf)", help="column radius r0 (method/scenes.md §7); 3-D only"),
        "height": Key("float", 0.05, "m", "(0, inf)", help="column height h0 (aspect ratio a = h0 / r0)"),
        "floor_radius": Key("float", 0.2, "m", "(0, inf)", help="radius of the floor disc (> the run-out)"),
        "floor_friction": Key("float", None, "", "[0, inf)",
                              help="Coulomb friction coefficient of the floor (docs/walls.md §3); "
                                   "omitted: the no-slip dummy wall"),
        "settle_time": Key("float", 0.1, "s", "[0, inf)", help="settling time inside the cylinder before release"),
        "K0": Key("float", DERIVED, "", "(0, 2]",
                  help="geostatic stress ratio; omitted: 1 - sin(phi) from [material] phi_deg"),
        "wall_layers": _WALLS,
    },
    "geometry": {     # walls, fills and sinks as data: the [[walls]], [[fill]], [[sinks]] tables (docs/geometry.md)
        "domain_lo": Key("list[float]", REQUIRED, "m", help="lower corner of the domain box ([x, z] or [x, y, z])"),
        "domain_hi": Key("list[float]", REQUIRED, "m", help="upper corner of the domain box"),
        "periodic": Key("list[str]", [], choices=("x", "y"), help="periodic axes of the domain box"),
        "settle_time": Key("float", 0.0, "s", "[0, inf)",
                           help="settling before t = 0 (the run starts at -settle_time; walls removed at 0 act then)"),
        "wall_layers": _WALLS,
    },
}

# Shape of a [[walls]] / [[fill]] item: exactly one of these keys (docs/geometry.md).
SHAPE_KEYS = ("box", "polygon", "polygon_file", "mesh_file")
_SHAPE = {
    "box": Key("coords", None, "m", help="two corners [[x0, z0], [x1, z1]] (3-D: [x, y, z])"),
    "polygon": Key("coords", None, "m", help="2-D: vertices [[x, z], ...] (closed automatically)"),
    "polygon_file": Key("str", None, help="2-D: polygon file (.csv/.txt x z columns, .wkt, .geojson), "
                                          "relative to the job file"),
    "mesh_file": Key("str", None, help="3-D: closed triangle mesh (.stl, .obj), relative to the job file"),
    "scale": Key("float", 1.0, "", "(0, inf)", help="mesh_file: scale factor to metres"),
    "offset": Key("list[float]", None, "m", help="mesh_file: offset added after scaling"),
    "extrude_y": Key("list[float]", None, "m", help="3-D: a polygon extruded over [y0, y1]"),
}

# Arrays of tables: [[walls]], [[fill]], [[sinks]] (only for [scene] kind = "geometry").
LIST_SECTIONS = {
    "walls": {
        "name": Key("str", REQUIRED, help="the wall's name (log, summary, events)"),
        **_SHAPE,
        "layers": Key("int", None, "", "[0, inf)",
                      help="keep the lattice points within layers x dx of the solid's surface; "
                           "omitted: [scene] wall_layers (a mesh_file: 0); 0: the whole solid"),
        "motion": Key("str", "fixed", choices=("fixed", "translate", "rotate", "table"),
                      help="rigid motion of this wall (docs/walls.md)"),
        "velocity": Key("list[float]", None, "m/s", help="translate: the wall's velocity"),
        "center": Key("list[float]", None, "m", help="rotate: the axis point (3-D: the axis is parallel to y)"),
        "omega": Key("float", 0.0, "1/s", help="rotate: angular velocity (rad/s), > 0 counter-clockwise in (x, z)"),
        "ramp_time": Key("float", 0.0, "s", "[0, inf)", help="translate/rotate: linear ramp from rest"),
        "start_time": Key("float", 0.0, "s", help="translate/rotate: the motion starts here"),
        "table": Key("coords", None, "s, m", help="table: rows [t, offset...] of the wall's position "
                                                   "offset, linear in between (docs/walls.md)"),
        "removed_at": Key("float", None, "s", help="the wall leaves the run at this time (a gate)"),
        "friction": Key("float", None, "", "[0, inf)",
                        help="Coulomb friction coefficient of the wall; omitted: no-slip (0: free slip)"),
    },
    "fill": {
        "name": Key("str", "granular", help="the region's name"),
        **_SHAPE,
        "stress": Key("str", "geostatic", choices=("geostatic", "seed"),
                      help="initial stress: geostatic under the free surface (K0), or the seed only"),
        "surface": Key("float", None, "m", help="geostatic: height of the free surface; omitted: the fill's top"),
        "K0": Key("float", DERIVED, "", "(0, 2]",
                  help="geostatic stress ratio; omitted: 1 - sin(phi) from [material] phi_deg"),
    },
    "sinks": {
        "name": Key("str", "sink", help="the sink's name"),
        "box": Key("coords", None, "m", help="granular particles inside this box leave the run"),
        "below": Key("float", None, "m", help="granular particles with z below this leave the run"),
        "stop_fraction": Key("float", None, "", "(0, 1]", help="end the run once this share of the initial "
                             "granular mass has left through the sinks (a silo emptied far enough)"),
        "stop_jammed": Key("float", None, "s", "(0, inf)", help="end the run when nothing has left for this "
                           "long after the discharge began (the orifice jammed)"),
        "orifice": Key("coords", None, "m", help="a line [[p0], [p1]] across the opening this sink drains, "
                                                  "reaching into the walls on both sides: its width is checked "
                                                  "(>= 4 dx) and reported (the Beverloo D)"),
        "symmetry_planes": Key("int", 0, "", "[0, 2]",
                               help="free-slip walls through the orifice's centre that make the run a half (1) "
                                    "or a quarter (2, 3-D) of the silo: the orifice line then starts at a "
                                    "symmetry plane, D is twice its gap, and the analysis reports the discharged "
                                    "mass and rate of the whole silo (2^n x the run's; docs/geometry.md)"),
        "rate_window": Key("list[float]", None, "s",
                           help="[t_a, t_b]: the steady discharge rate over these times instead of between 10 % "
                                "and 60 % of the fill out (a silo too wide to empty that far in a run; the "
                                "level must stay above 2.5 D through it: analysis/discharge.py)"),
    },
}

MATERIAL_PRESETS = ("table1", "table2", "table4", "collapse", "elastic")
MATERIAL_MODELS = ("hypoplastic_bagnold", "elastic")

MATERIAL_COMMON = {
    "preset": Key("str", None, choices=MATERIAL_PRESETS,
                  help="parameter table from mpigran.materials.presets (method/constitutive_model.md §9); "
                       "keys given in the job override it"),
    "model": Key("str", DERIVED, choices=MATERIAL_MODELS,
                 help='constitutive model; omitted: from the preset ("elastic" for preset '
                      '"elastic"), or without a preset "elastic" if E/nu/rho are given, '
                      'else "hypoplastic_bagnold"'),
}


def _c(name):
    return Key("float", REQUIRED, help=f"hypoplastic constant {name} (eq. 3)")


MATERIAL_GRANULAR = {
    "c1": _c("c1"), "c2": _c("c2"), "c3": _c("c3"), "c4": _c("c4"),
    "e_min": Key("float", REQUIRED, "", "(0, inf)", help="minimum void ratio (eq. 6)"),
    "p1": Key("float", REQUIRED, help="e_crt = p1 + p2 exp(p3 s) (eq. 7)"),
    "p2": Key("float", REQUIRED, help="see p1"),
    "p3": Key("float", REQUIRED, "1/kPa", help="see p1; s = |tr T| (method/constitutive_model.md §3); resolved to 1/Pa"),
    "q1": Key("float", REQUIRED, help="a = q1 + q2 exp(q3 s) (eq. 7)"),
    "q2": Key("float", REQUIRED, help="see q1"),
    "q3": Key("float", REQUIRED, "1/kPa", help="see q1; resolved to 1/Pa"),
    "k_v": Key("float", REQUIRED, "Pa s^2", "[0, inf)", help="Bagnold coefficient (method/constitutive_model.md §4)"),
    "alpha_i_deg": Key("float", REQUIRED, "deg", "(0, 90)",
                       help="Bagnold internal angle (resolved also as alpha_i in rad)"),
    "phi_deg": Key("float", None, "deg", "(0, 90)",
                   help="friction angle, analytic targets only (resolved also as phi in rad)"),
    "rho_s": Key("float", REQUIRED, "kg/m^3", "(0, inf)", help="grain density; rho = rho_s / (1 + e)"),
    "e0": Key("float", REQUIRED, "", "(0, inf)", help="initial void ratio, e_min <= e0 <= e_max"),
    "p_tol": Key("float", _MD["p_tol"], "Pa", "(0, inf)", help="cut-off: tr T >= -p_tol resets T to the seed (method/constitutive_model.md §6.2)"),
    "p_seed": Key("float", _MD["p_seed"], "Pa", "(0, inf)", help="seed state T = -p_seed I; needs 3 p_seed > p_tol"),
    "tension_cutoff": Key("str", "isotropic", choices=("isotropic", "rankine"),
                          help='"isotropic": a cut-off point is reset to the seed; "rankine": tensile '
                               'principal stresses are clipped to K_a times the major compression, '
                               'K_a from phi_deg (docs/rest_state.md)'),
    "eps_crt": Key("float", _MD["eps_crt"], "", "(0, inf)", help="guard e_crt >= e_min + eps_crt (method/constitutive_model.md §6.3)"),
    "e_max": Key("float", _MD["e_max"], "", "(0, inf)", help="void-ratio cap (method/constitutive_model.md §6.4)"),
    "gasified_trace": Key("float", _MD["gasified_trace"], "Pa", "[0, inf)",
                          help="isotropic sigma_v dropped where tr D > 0 and |tr sigma_h| < this (method/constitutive_model.md §4)"),
    "bagnold": Key("bool", _MD["bagnold"], help="include the collisional (Bagnold) stress"),
    # Intergranular strain (Niemunis & Herle 1997; docs/rest_state.md): an elastic range
    # for strain cycles smaller than igs_R, so resting bodies do not ratchet. Off: eq. 3 as is.
    "intergranular_strain": Key("bool", _MD["intergranular_strain"],
                                help="intergranular-strain extension of eq. 3 (docs/rest_state.md)"),
    "igs_R": Key("float", 1e-4, "", "(0, 1)", help="size of the elastic range (strain)"),
    "igs_m_R": Key("float", 5.0, "", "[1, inf)", help="stiffness multiplier after a 180 deg strain reversal"),
    "igs_m_T": Key("float", 2.0, "", "[1, inf)", help="stiffness multiplier after a 90 deg change of direction"),
    "igs_beta_r": Key("float", 0.5, "", "(0, inf)", help="exponent of the intergranular-strain evolution"),
    "igs_chi": Key("float", 6.0, "", "(0, inf)", help="exponent of the stiffness interpolation rho^chi"),
    "igs_damping": Key("float", 0.0, "s", "[0, inf)",
                       help="small-strain damping: Rayleigh time beta of a viscous stress beta (1 - rho^chi) m_R L:D "
                            "inside the intergranular strain's elastic range (damping ratio pi f beta at "
                            "frequency f; docs/rest_state.md); 0: off"),
    "igs_damping_cutoff": Key("float", 0.0, "Hz", "[0, inf)",
                              help="low-pass the damping stress above this frequency (a Maxwell element: "
                                   "no h^2 time-step limit, damping ratio pi f beta / (1 + (f/f_c)^2)); "
                                   "0: the instantaneous Rayleigh stress"),
}

MATERIAL_ELASTIC = {
    "E": Key("float", REQUIRED, "Pa", "(0, inf)", help="Young's modulus"),
    "nu": Key("float", 0.3, "", "[0, 0.5)", help="Poisson's ratio"),
    "rho": Key("float", REQUIRED, "kg/m^3", "(0, inf)", help="density"),
}

MATERIAL_BY_MODEL = {"hypoplastic_bagnold": MATERIAL_GRANULAR, "elastic": MATERIAL_ELASTIC}

OUTPUT_FIELDS = ("id", "x", "v", "rho", "e", "sigma", "sigma_h", "p", "kind", "m", "L")   # L: velocity gradient [particle, 3, 3]

SECTIONS = {
    "numerics": {
        "integrator": Key("str", "predictor_corrector",
                          choices=tuple(_INTEGRATORS),
                          help="time integrator (method/time_stepping.md §1); "
                               + "; ".join(f"{old}: deprecated name of {new}" for old, new in _OLD_INTEGRATORS.items())),
        "chi": Key("float", 0.1, "", "(0, 1]", help="Courant factor of eq. 30"),
        "c": Key("float", 80.0, "m/s", "(0, inf)", help="numerical sound speed (eq. 30, Pi_ij)"),
        "c_from_state": Key("bool", True, help="raise c to the state's wave speed (method/time_stepping.md §3)"),
        "alpha_av": Key("float", 0.01, "", "[0, inf)", help="Monaghan viscosity alpha (method/stabilisers.md §1)"),
        "beta_av": Key("float", 0.0, "", "[0, inf)", help="Monaghan viscosity beta"),
        "alpha_non_affine": Key("float", 0.0, "", "[0, inf)",
                                help="a second Monaghan Pi_ij on the velocity minus its linear part "
                                     "(damps particle-scale noise, not smooth flow; docs/rest_state.md)"),
        "wall_shear": Key("str", "none", choices=("none", "gravity"),
                          help="the shear part of a wall's dummy stress (physics/wall_traction.py, "
                               "docs/rest_state.md §3): none = the Shepard average of the material's; "
                               "gravity = plus the gradient along the wall normal that the tangential "
                               "weight gives (exact for a layer on an incline; wrong at walls parallel to g)"),
        "wall_stick_stiffness": Key("float", 0.0, "", "[0, 1]",
                                    help="kappa of the static friction of Coulomb walls: where the material "
                                         "sticks, a tangential spring k = kappa rho c^2 / h on its slip over "
                                         "the wall row, capped by the cone (docs/walls.md §3.6); 0 = off"),
        "non_affine_walls": Key("bool", True,
                                help="the non-affine Pi_ij also on wall-granular pairs; false: granular pairs "
                                     "only (docs/rest_state.md §3 measures both)"),
        "delta_stress": Key("float", 0.0, "", "[0, 1]",
                            help="delta of a diffusion of sigma_h, delta h c times an SPH Laplacian that is "
                                 "zero for a linear field (physics/stress_diffusion.py, docs/rest_state.md §3); "
                                 "0 = off"),
        "renormalise": Key("bool", True, help="corrected kernel gradient (method/kernel_and_operators.md §3)"),
        "renorm_det_min": Key("float", 0.1, "", "[0, inf)", help="fallback where det A_i < this"),
        "renorm_cond_max": Key("float", 1e3, "", "[1, inf)", help="fallback where cond A_i > this"),
        "dt": Key("float", 0.0, "s", "[0, inf)", help="fixed time step; 0 = adaptive"),
        "dt_floor_ratio": Key("float", 1e-3, "", "(0, 1)",
                              help="stop when dt < this * initial dt (method/time_stepping.md §5)"),
        "dgamma_max": Key("float", 1e-4, "", "(0, inf)", help="strain increment per step, imposed-velocity scenes"),
        "c_s": Key("float", 0.5, "", "(0, inf)", help="stress-ODE stability factor, imposed-velocity scenes"),
        "visc_C": Key("float", 0.125, "", "(0, inf)", help="viscous limit dt <= C h^2 / nu"),
        "regularise_interval": Key("int", 100, "steps", "[0, inf)",
                                   help="MLS stress filter every N steps; 0 = off (docs/numerics.md)"),
        "regularise_period": Key("float", 0.0, "h/c", "[0, inf)",
                                 help="if > 0: MLS filter each time t crosses a multiple of this x h/c "
                                      "(c = numerics.c) instead of every regularise_interval steps"),
        "regularise_weight": Key("str", "hat", choices=("sph", "hat"),
                                 help="MLS filter weight: the Wendland kernel, or a linear hat (damps 2dx modes more)"),
        "regularise_cond_max": Key("float", 1e4, "", "(1, inf)",
                                   help="leave a particle unfiltered where cond(MLS moment matrix) exceeds this"),
        "wall_repulsion": Key("bool", True, help="short-range wall repulsion (walls.md §1.4)"),
        "pair_reuse": Key("bool", True, help="reuse the pair list of a step's first evaluation in its later ones (skin from the step's max speed; results equal to round-off)"),
    },
    "time": {
        "t_end": Key("float", REQUIRED, "s", "(0, inf)", help="end time"),
        "max_steps": Key("int", 0, "", "[0, inf)", help="stop after this many steps; 0 = unlimited"),
    },
    "output": {
        "path": Key("str", DERIVED, help='output folder; omitted: "runs/<job file stem>"; '
                                         "resolved to an absolute path"),
        "interval": Key("float", DERIVED, "s", "(0, inf)",
                        help="snapshot interval; omitted: t_end / 20; > t_end only warns"),
        "fields": Key("list[str]", ["id", "x", "v", "rho", "e", "sigma", "p"],
                      choices=OUTPUT_FIELDS, help="particle fields written to snapshots"),
        "precision": Key("str", "float64", choices=("float64", "float32"), help="snapshot float type"),
        "checkpoint_interval": Key("float", 0.0, "s", "[0, inf)", help="restart files; 0 = at end only"),
        "xdmf": Key("bool", True, help="write the XDMF index"),
        "plots": Key("bool", True, help="write PNG plots at the end"),
        "pictures": Key("int", 0, "snapshots", "[0, inf)", help="gravity scenes: also a particle picture "
                        "(speed) of every N-th snapshot in <run>/pictures/ at the end; 0 = only the final one"),
        "progress_interval": Key("float", 5.0, "s (wall)", "(0, inf)", help="progress line every this wall time"),
    },
    "parallel": {
        "decomposition": Key("str", "rcb", choices=("rcb",), help="domain decomposition"),
        "rebalance_threshold": Key("float", 0.2, "", "[0, inf)", help="load imbalance (max / mean - 1) that triggers a rebalance"),
        "rebalance_check_interval": Key("int", 50, "steps", "[1, inf)", help="check the imbalance every N steps"),
    },
    "element": {
        "method": Key("str", "Radau", choices=("Radau", "BDF", "LSODA", "DOP853"),
                      help="scipy solve_ivp method of the stress-point driver"),
        "rtol": Key("float", 1e-8, "", "(0, 1e-2]", help="relative tolerance"),
        "atol": Key("float", 1e-6, "Pa", "(0, inf)", help="absolute tolerance"),
        "n_out": Key("int", 1000, "", "[2, inf)", help="output points"),
    },
    "guard": {
        "v_max": Key("float", 100.0, "m/s", "(0, inf)", help="stop when any |v| exceeds this"),
    },
}

# Top-level order of sections (also the order of dump_toml and the docs).
SECTION_ORDER = ("scene", "material", "numerics", "time", "output", "parallel", "element", "guard")
