#!/usr/bin/env python3
"""Write the 2-D silo and hopper job files (issue 18; docs/method/scenes.md §10).

    scripts/make_silo_jobs.py            # jobs/silo2d.toml, jobs/hopper2d.toml, jobs/silo3d.toml, jobs/silo/*.toml

The Beverloo series varies the orifice width D, which sits inside the [[walls]] polygons, so
each width is its own committed job (a user can read and edit every one); this script is how
they were made. Lengths in m. Silo: interior width W, wall thickness T (>= 2h at the coarsest
dx of the study, 6 mm), the fill a box W x H_fill on the floor, a plug in the orifice removed at
t = 0, the sink 8 cm below the floor. Hopper: the floor replaced by two walls inclined at
``half_angle`` from the vertical down to the orifice.
"""
from __future__ import annotations

import argparse
import math
import os

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
RHO_B = 1095.0 / 1.87          # bulk density of the collapse set at e0 = 0.870 (kg/m^3)

COMMON = """
[material]
preset = "collapse"   # the paper's collapse set (phi 22 deg), at its stationary void ratio
e0 = 0.870
intergranular_strain = true   # at rest means at rest (docs/rest_state.md)
igs_m_R = 1.0
igs_m_T = 1.0

[numerics]
alpha_non_affine = 0.5
regularise_interval = 0
chi = 1.0             # without the MLS filter chi changes the time step alone: 0.21 % in the collapse run-out from 0.25 to 1 (docs/validation/collapse)
c = 40.0

[time]
t_end = {t_end}       # s: {t_note}

[output]
interval = {interval}
"""


def _common(t_end, interval, C, C_note):
    return COMMON.format(t_end=t_end, interval=interval,
                         t_note=f"~70 % of the fill out at the Beverloo rate with C = {C} ({C_note})")


def _pts(p):
    return "[" + ", ".join(f"[{x:.6g}, {z:.6g}]" for x, z in p) + "]"


def t_end_for(D, mass, dim=2, C=0.45):
    w = C * RHO_B * math.sqrt(9.81) * D ** (1.5 if dim == 2 else 2.5)
    return round(0.7 * mass / w + 0.2, 1)


def _walls_and_outlet(left, right, plug, below, orifice, stop):
    """The [[walls]] (two polygons and the plug removed at t = 0) and the [[sinks]] outlet of a
    2-D silo or hopper: ``plug`` and ``orifice`` are two points each, ``stop`` the stop_fraction."""
    return f"""
[[walls]]
name = "left"
polygon = {_pts(left)}

[[walls]]
name = "right"
polygon = {_pts(right)}

[[walls]]
name = "plug"
box = {_pts(plug)}
removed_at = 0.0

[[sinks]]
name = "outlet"
below = {below:.6g}
orifice = {_pts(orifice)}   # across the opening, into both walls: D measured here
stop_fraction = {stop}   # past the analysis's window (the fill 2.5 D high, or 60 % out): no need to run further
stop_jammed = 0.2     # s: an arch over the orifice (at D <= ~6 dx, docs/method/scenes.md §10) ends the run
"""


def silo_width(D, dx=0.004, base=0.16):
    """The 2-D silo's width: base, or wider where the rate could feel the walls: W >= 2.5 D and
    W >= D + 30 dx (Mankoc et al. 2007, in grains; here in dx), the orifice centred on the
    lattice ((W - D) / 2 a whole number of dx)."""
    need = max(base, 2.5 * D, D + 30 * dx)
    k = math.ceil(round((need - D) / (2 * dx), 9))
    return round(D + 2 * k * dx, 9)


def silo2d(D, W=0.16, H_fill=0.12, T=0.024, dx=0.004, wall_height=None, note=""):
    c = 0.5 * W
    Hw = wall_height or round(H_fill * 1.5, 6)
    a, b = c - 0.5 * D, c + 0.5 * D
    left = [(-T, -T), (a, -T), (a, 0.0), (0.0, 0.0), (0.0, Hw), (-T, Hw)]
    right = [(W + T, -T), (W + T, Hw), (W, Hw), (W, 0.0), (b, 0.0), (b, -T)]
    mass = W * H_fill * RHO_B
    # the analysis's window ends when the fill is 2.5 D high (analysis/discharge.py): stop just after
    stop = min(round(min(0.6, 1.0 - 2.5 * D / H_fill) + 0.03, 2), 0.53)   # 0.53: a window of >= 40 % of the fill is enough
    t_end = t_end_for(D, mass)
    return f"""# 2-D flat-bottomed silo, orifice D = {D * 1e3:g} mm (docs/method/scenes.md §10, issue 18){note}
# Interior {W:g} m wide, filled {H_fill:g} m high; walls = two L-shaped polygons {T:g} m thick
# (>= 2h at dx 6 mm); a plug closes the orifice until t = 0; particles 8 cm below the floor leave
# (the sink). Reported: the steady discharge rate W (slope of the discharged mass between 10 % and
# 60 % of the fill out), its constancy, discharge.png / discharge.csv. Written by scripts/make_silo_jobs.py.
[scene]
kind = "geometry"
dx = {dx}
h_over_dx = 2.0
domain_lo = [{-T - 0.004:.6g}, -0.16]
domain_hi = [{W + T + 0.004:.6g}, {Hw + 0.02:.6g}]
settle_time = 0.1     # the plug holds the fill from t = -0.1 s
wall_layers = 4

[[fill]]
name = "grain"
box = [[0.0, 0.0], [{W:.6g}, {H_fill:.6g}]]
{_walls_and_outlet(left, right, [(a, -T), (b, 0.0)], -0.08, [(a - 0.004, -0.5 * T), (b + 0.004, -0.5 * T)], stop)}""" + _common(t_end, 0.05, C=0.45, C_note="measured 0.4-0.5 in 2-D at D = 24 mm")


def hopper2d(D, W=0.16, H_fill=0.12, T=0.024, half_angle=30.0, dx=0.004):
    """A hopper: vertical walls down to z = 0, then walls inclined at half_angle from the
    vertical converging to the orifice at z = -depth (depth from the angle)."""
    c = 0.5 * W
    a, b = c - 0.5 * D, c + 0.5 * D
    depth = (a - 0.0) / math.tan(math.radians(half_angle))       # vertical extent of the funnel
    Hw = 1.5 * H_fill
    tn = T / math.sin(math.radians(half_angle))                   # horizontal thickness of the slanted wall
    zb = -depth
    left = [(-T, Hw), (-T, 0.0), (a - tn, zb), (a - tn, zb - T), (a, zb - T), (a, zb), (0.0, 0.0), (0.0, Hw)]
    right = [(W, Hw), (W, 0.0), (b, zb), (b, zb - T), (b + tn, zb - T), (b + tn, zb), (W + T, 0.0), (W + T, Hw)]
    mass = (W * H_fill + 0.5 * (W + D) * depth) * RHO_B
    t_end = t_end_for(D, mass)
    funnel = [(0.0, 0.0), (a, zb), (b, zb), (W, 0.0)]
    return f"""# 2-D hopper: vertical walls, then a funnel inclined {half_angle:g} deg from the vertical down to an
# orifice D = {D * 1e3:g} mm (docs/method/scenes.md §10, issue 18). The fill is the box above the funnel plus
# the funnel itself (a polygon); a plug closes the orifice until t = 0. Written by scripts/make_silo_jobs.py.
[scene]
kind = "geometry"
dx = {dx}
h_over_dx = 2.0
domain_lo = [{-T - 0.004:.6g}, {zb - 0.16:.6g}]
domain_hi = [{W + T + 0.004:.6g}, {Hw + 0.02:.6g}]
settle_time = 0.1
wall_layers = 4

[[fill]]
name = "bin"
box = [[0.0, 0.0], [{W:.6g}, {H_fill:.6g}]]

[[fill]]
name = "funnel"
polygon = {_pts(funnel)}
{_walls_and_outlet(left, right, [(a, zb - T), (b, zb)], zb - 0.08, [(a - 0.004, zb - 0.5 * T), (b + 0.004, zb - 0.5 * T)], 0.6)}""" + _common(t_end, 0.05, C=0.45, C_note="measured 0.4-0.5 in 2-D at D = 24 mm")


def silo3d(D, R=0.04, T=0.02, H_fill=0.05, dx=0.005, meshes="geometry"):
    """The 3-D silo from STL meshes (scripts/make_silo_mesh.py): the wall + floor with the
    orifice as one closed mesh, the fill as the interior mesh up to H_fill."""
    r = 0.5 * D
    mass = math.pi * R * R * H_fill * RHO_B
    t_end = t_end_for(D, mass, dim=3, C=0.5)        # 3-D: C ~ 0.58 for sand (Nedderman 1992)
    m = f"{meshes}/silo3d_R40_D{D * 1e3:g}mm.stl"         # relative to the job file
    return f"""# 3-D flat-bottomed cylindrical silo, orifice D = {D * 1e3:g} mm, from STL meshes (docs/geometry.md, issue 18):
# inner radius {R:g} m, wall and floor {T:g} m thick (>= 2h at dx 5 mm), filled {H_fill:g} m high (the interior
# mesh); a plug (a box minus the wall) closes the orifice until t = 0; particles 6 cm below the floor leave.
# Coarse: dx = 5 mm, D = {D / dx:g} dx. Meshes by scripts/make_silo_mesh.py, this file by scripts/make_silo_jobs.py.
[scene]
kind = "geometry"
dim = 3
dx = {dx}
h_over_dx = 2.0
domain_lo = [-0.065, -0.065, -0.14]
domain_hi = [0.065, 0.065, 0.1]
settle_time = 0.05
wall_layers = 4

[[fill]]
name = "grain"
mesh_file = "{meshes}/silo3d_R40_fill.stl"

[[walls]]
name = "silo"
mesh_file = "{m}"     # wall + floor with the orifice: one closed body

[[walls]]
name = "plug"
box = [[{-r:.6g}, {-r:.6g}, {-T:.6g}], [{r:.6g}, {r:.6g}, 0.0]]     # minus the silo: the orifice's points
removed_at = 0.0

[[sinks]]
name = "outlet"
below = -0.06
orifice = [[{-r - 0.004:.6g}, 0.0, {-0.5 * T:.6g}], [{r + 0.004:.6g}, 0.0, {-0.5 * T:.6g}]]
stop_fraction = 0.6
stop_jammed = 0.2
""" + _common(t_end, 0.05, C=0.5, C_note="3-D: ~0.58 for sand, Nedderman 1992")


# The quarter silo (3-D Beverloo series): one silo wide enough for the largest orifice, 2 R >= D + 30 dx
# (Mankoc et al. 2007) and >= 2.5 D, between two free-slip symmetry planes x = 0 and y = 0 (a quarter of
# the particles); filled high enough that the level stays above 2.5 D through the rate window.
QUARTER = {"R": 0.1, "T": 0.02, "H_fill": 0.15, "H_wall": 0.17, "dx": 0.005, "window": (0.25, 0.75),
           "z_sink": -0.045}


def silo3d_quarter(D, meshes="../geometry"):
    q = QUARTER
    R, T, dx = q["R"], q["T"], q["dx"]
    r = 0.5 * D
    ta, tb = q["window"]
    z_sink = q["z_sink"]        # 2.5 h below the floor's underside: the jet is in free fall there
    return f"""# 3-D flat-bottomed cylindrical silo, orifice D = {D * 1e3:g} mm, as a quarter between two symmetry planes
# (issue 18, docs/method/scenes.md §10): inner radius {R:g} m (2 R >= D + 30 dx and >= 2.5 D for D <= 50 mm),
# wall and floor {T:g} m thick (>= 2h), filled {q["H_fill"]:g} m high; the planes x = 0 and y = 0 are free-slip walls
# (friction 0) down to the sink, so the run holds a quarter of the silo and the analysis reports the
# whole silo's mass and rate (symmetry_planes = 2). A plug closes the orifice until t = 0; particles
# {-z_sink:g} m below the floor leave. The rate is measured from {ta:g} to {tb:g} s (a silo this wide would take
# seconds to empty by 10 %: rate_window). Coarse: dx = {dx * 1e3:g} mm, D = {D / dx:g} dx.
# Meshes by scripts/make_silo_mesh.py --quarter, this file by scripts/make_silo_jobs.py.
[scene]
kind = "geometry"
dim = 3
dx = {dx}
h_over_dx = 2.0
domain_lo = [{-T - dx:.6g}, {-T - dx:.6g}, {z_sink - 0.015:.6g}]
domain_hi = [{R + T + dx:.6g}, {R + T + dx:.6g}, {q["H_wall"] + dx:.6g}]
settle_time = 0.05
wall_layers = 4

[[fill]]
name = "grain"
mesh_file = "{meshes}/silo3d_q_R{R * 1e3:g}_fill.stl"

[[walls]]
name = "silo"
mesh_file = "{meshes}/silo3d_q_R{R * 1e3:g}_D{D * 1e3:g}mm.stl"     # quarter wall + floor with the orifice: one closed body

[[walls]]
name = "symmetry_x"   # the plane x = 0
box = [[{-T:.6g}, {-T:.6g}, {z_sink - 0.005:.6g}], [0.0, {R + T:.6g}, {q["H_wall"]:.6g}]]
friction = 0.0        # free slip: the symmetry plane

[[walls]]
name = "symmetry_y"   # the plane y = 0
box = [[0.0, {-T:.6g}, {z_sink - 0.005:.6g}], [{R + T:.6g}, 0.0, {q["H_wall"]:.6g}]]
friction = 0.0

[[walls]]
name = "plug"
box = [[0.0, 0.0, {-T:.6g}], [{r:.6g}, {r:.6g}, 0.0]]     # minus the silo: the orifice's points
removed_at = 0.0

[[sinks]]
name = "outlet"
below = {z_sink:g}
orifice = [[{-0.5 * T:.6g}, 0.0001, {-0.5 * T:.6g}], [{r + 0.004:.6g}, 0.0001, {-0.5 * T:.6g}]]   # from the plane x = 0: half of D
symmetry_planes = 2
rate_window = [{ta:g}, {tb:g}]
stop_jammed = 0.2
""" + COMMON.format(t_end=tb, interval=0.05, t_note="the end of the rate window")


def quarter_meshes(Ds, out):
    """The quarter silo's meshes (one per orifice) and its fill, by scripts/make_silo_mesh.py."""
    import subprocess
    import sys
    q = QUARTER
    tool = os.path.join(ROOT, "scripts", "make_silo_mesh.py")
    for i, D in enumerate(Ds):
        args = [sys.executable, tool, "--quarter", "--radius", f"{q['R']}", "--wall", f"{q['T']}",
                "--height", f"{q['H_wall']}", "--orifice", f"{D}", "--floor", f"{q['T']}",
                "--out", os.path.join(out, f"silo3d_q_R{q['R'] * 1e3:g}_D{D * 1e3:g}mm.stl")]
        if i == 0:
            args += ["--fill-out", os.path.join(out, f"silo3d_q_R{q['R'] * 1e3:g}_fill.stl"),
                     "--fill-height", f"{q['H_fill']}"]
        subprocess.run(args, check=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=os.path.join(ROOT, "jobs"))
    a = ap.parse_args()
    sub = os.path.join(a.out, "silo")
    os.makedirs(sub, exist_ok=True)
    files = {os.path.join(a.out, "silo2d.toml"): silo2d(0.024),
             os.path.join(a.out, "hopper2d.toml"): hopper2d(0.024)}
    for D in (0.016, 0.020, 0.024, 0.032, 0.040, 0.048):
        # wide orifices need a taller fill: the window ends at 2.5 D of fill (Beverloo et al. 1961)
        tall = D >= 0.032
        W = silo_width(D)
        note = "\n# Filled 0.2 m: the fill must stay above 2.5 D over the analysis window." if tall else ""
        if W > 0.16:
            note += f"\n# {W:g} m wide: the width must be >= 2.5 D and >= D + 30 dx (Mankoc et al. 2007)."
        files[os.path.join(sub, f"silo2d_D{D * 1e3:g}.toml")] = silo2d(D, W=W, H_fill=0.2 if tall else 0.12, note=note)
    files[os.path.join(sub, "silo2d_D24_wide.toml")] = silo2d(
        0.024, W=0.24, note="\n# The wide check: 0.24 m instead of 0.16 m (Mankoc et al. 2007: the rate must not change).")
    files[os.path.join(sub, "silo2d_D24_tall.toml")] = silo2d(
        0.024, H_fill=0.24, note="\n# The clepsydra check: filled twice as high; the rate must not change.")
    files[os.path.join(a.out, "silo3d.toml")] = silo3d(0.025)      # the STL example (too narrow for a rate)
    quarter_D = (0.030, 0.040, 0.050)
    for D in quarter_D:
        files[os.path.join(sub, f"silo3d_q_D{D * 1e3:g}.toml")] = silo3d_quarter(D)
    quarter_meshes(quarter_D, os.path.join(a.out, "geometry"))
    for path, text in files.items():
        with open(path, "w") as fh:
            fh.write(text)
        print(path)


if __name__ == "__main__":
    main()
