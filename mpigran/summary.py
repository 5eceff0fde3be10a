"""End-of-run summary: the scene's measured results with units and references, the guard
counts, and where the outputs are -- from a run folder's summary.json (``mpigran summary RUN``,
and rank 0 after "completed"). Also the run's particle pictures (``output.pictures``)."""
from __future__ import annotations

import glob
import json
import os

from .io.xdmf import PARAVIEW_SCRIPT, XDMF_NAME

FINAL_PICTURE = "particles.png"
PICTURE_DIR = "pictures"


class SummaryError(ValueError):
    """No finished run at the given path."""


def g3(v, unit=""):
    if v is None:
        return "n/a"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, (int, float)):
        return f"{v:.3g}{' ' + unit if unit else ''}"
    return str(v)


def versus(v, ref, unit="", name="reference"):
    """'0.62; Lube 2005: 0.6 (+3.3 %)' -- the value, its reference and the relative difference."""
    text = g3(v, unit)
    if ref is not None and v is not None:
        rel = f" ({100 * (v / ref - 1):+.1f} %)" if ref else ""
        text += f"; {name}: {g3(ref, unit)}{rel}"
    return text


def _collapse(m, used):
    used |= {"runout_final_m", "runout_ratio", "lube_2005_prediction", "t_rest_s", "t_end_s",
             "height_at_wall_final_m", "peak_kinetic_energy_J_per_m", "peak_kinetic_energy_J", "t_peak_ke_s",
             "creep_max_speed_after_rest", "max_speed_at_end", "dynamic_share_tracked"}
    rest = (f"at rest from t = {g3(m.get('t_rest_s'), 's')} (kinetic energy < 1 % of its peak)"
            if m.get("t_rest_s") is not None else "not at rest by the end")
    lines = [f"run-out {g3(m.get('runout_final_m'), 'm')} at t = {g3(m.get('t_end_s'), 's')}, {rest}",
             f"(L - L0)/L0 = {versus(m.get('runout_ratio'), m.get('lube_2005_prediction'), name='Lube 2005')}",
             f"height at the wall {g3(m.get('height_at_wall_final_m'), 'm')}; peak kinetic energy "
             + (f"{g3(m['peak_kinetic_energy_J'], 'J')}" if "peak_kinetic_energy_J" in m    # 3-D
                else f"{g3(m.get('peak_kinetic_energy_J_per_m'), 'J/m')}")
             + f" at t = {g3(m.get('t_peak_ke_s'), 's')}"]
    if "creep_max_speed_after_rest" in m:
        lines.append(f"creep after rest: max speed {g3(m['creep_max_speed_after_rest'], 'm/s')}, "
                     f"at the end {g3(m.get('max_speed_at_end'), 'm/s')}")
    share = m.get("dynamic_share_tracked")
    if isinstance(share, dict) and share:
        lines.append("dynamic share sigma_v,zz/sigma_zz (max over time, tracked particles): "
                     + ", ".join(f"{k} {g3(v)}" for k, v in share.items()))
    return lines


def _incline(m, used):
    used |= {"surface_speed_sph", "surface_speed_model", "surface_speed_paper", "mu_ss", "L2_error_model",
             "L2_error_paper", "t_steady_s", "steady_reached", "settled_height_m", "mean_density",
             "mean_speed_final", "B_model", "B_paper"}
    return [f"surface speed {versus(m.get('surface_speed_sph'), m.get('surface_speed_model'), 'm/s', 'analytic (mu_ss = ' + g3(m.get('mu_ss')) + ')')}"
            f"; paper's tan 25 deg: {g3(m.get('surface_speed_paper'), 'm/s')}",
            f"L2 error of v_x(z): {g3(m.get('L2_error_model'))} against the model-consistent profile, "
            f"{g3(m.get('L2_error_paper'))} against the paper's",
            f"steady from t = {g3(m.get('t_steady_s'), 's')} (over the averaged snapshots: "
            f"{g3(m.get('steady_reached'))}); layer-mean v_x at the end {g3(m.get('mean_speed_final'), 'm/s')}; "
            f"settled height {g3(m.get('settled_height_m'), 'm')}, mean density {g3(m.get('mean_density'), 'kg/m^3')}"]


def _drum(m, used):
    used |= {"inclination_deg", "paper_inclination_deg", "flowing_depth_m", "paper_depth_m",
             "flowing_depth_eta_m", "first_avalanche_t_s", "first_avalanche_peak_speed",
             "depth_deviation_pct", "inclination_deviation_pct", "steady_from_s", "steady_snapshots"}
    lines = [f"first avalanche at t = {g3(m.get('first_avalanche_t_s'), 's')} (peak speed "
             f"{g3(m.get('first_avalanche_peak_speed'), 'm/s')}); steady from t = {g3(m.get('steady_from_s'), 's')}, "
             f"{g3(m.get('steady_snapshots'))} snapshots"]
    if "inclination_deg" in m:
        lines += [f"surface inclination {versus(m['inclination_deg'], m.get('paper_inclination_deg'), 'deg', 'paper Table 5')}",
                  f"flowing depth {versus(m.get('flowing_depth_m'), m.get('paper_depth_m'), 'm', 'paper Table 5')}"
                  f" (by eta: {g3(m.get('flowing_depth_eta_m'), 'm')})"]
    return lines


def _geometry(m, used):
    """A geometry job: the discharge through its sinks (silo, hopper), else the body's motion."""
    used |= {"jammed_at_s", "discharge_rate", "discharge_rate_r2", "discharge_rate_half_ratio", "steady_window",
             "discharged_fraction_final", "mass_balance_error", "granular_mass_initial", "discharged_mass_final",
             "front_final_m", "peak_kinetic_energy", "max_speed_at_end"}
    if "discharged_mass_final" not in m:
        return [f"front at the end {g3(m.get('front_final_m'), 'm')}, peak kinetic energy "
                f"{g3(m.get('peak_kinetic_energy'))}, max speed at the end {g3(m.get('max_speed_at_end'), 'm/s')}"]
    win = m.get("steady_window") or {}
    fr = win.get("discharged_fraction")
    rate = (f"steady discharge rate W = {g3(m.get('discharge_rate'))} (kg/m/s in 2-D, kg/s in 3-D) from "
            f"{100 * fr[0]:.0f} to {100 * fr[1]:.0f} % discharged, first/second half {g3(m.get('discharge_rate_half_ratio'))}"
            if m.get("discharge_rate") is not None and fr else
            "no steady discharge rate (less than 15 % of the fill passed the window: run longer)")
    if m.get("jammed_at_s") is not None:
        rate += f"; the orifice jammed at t = {g3(m['jammed_at_s'], 's')} (an arch: no discharge since)"
    return [rate, f"discharged {g3(m.get('discharged_mass_final'))} of {g3(m.get('granular_mass_initial'))} "
                  f"({g3(100 * (m.get('discharged_fraction_final') or 0))} %); mass balance error "
                  f"{g3(m.get('mass_balance_error'))}; discharge.png, discharge.csv"]


SCENES = {"collapse": _collapse, "incline": _incline, "drum": _drum, "geometry": _geometry}


def measured_lines(scene, m):
    if not isinstance(m, dict) or not m:
        return []
    if "error" in m and len(m) == 1:
        return [f"post-processing failed: {m['error']}"]
    used = set()
    lines = SCENES[scene](m, used) if scene in SCENES else []
    other = [f"{k} = {g3(v)}" for k, v in m.items() if k not in used and isinstance(v, (int, float, bool))]
    if other:
        lines.append(("measured: " if not lines else "also: ") + ", ".join(other))
    return lines


def guard_line(s):
    gc = s.get("guard_counts", {})
    parts = []
    if gc:
        parts.append(f"tension cut-off {gc.get('tension_cutoff', 0)}, e capped at e_max {gc.get('cap_e_max', 0)} / "
                     f"e_min {gc.get('cap_e_min', 0)} (particle-steps)")
    parts.append(f"renormalisation fallback {s.get('renorm_fallback_last', 0)} particles (last step)")
    parts.append(f"rebalances {s.get('rebalances', 0)}")
    return "guards: " + "; ".join(parts)


def memory_lines(s):
    """Peak resident memory of the run (summary.json's peak_rss_bytes; absent in older runs)."""
    rss = s.get("peak_rss_bytes")
    if not rss or not s.get("particles"):
        return []
    return [f"memory: peak {rss['max_rank'] / 1e9:.3g} GB on the largest rank, {rss['sum'] / 1e9:.3g} GB "
            f"in all = {rss['sum'] / s['particles']:.0f} B per particle (fixed costs included)"]


def output_lines(run_dir):
    lines = [f"run folder {run_dir}"]
    xdmf = os.path.join(run_dir, XDMF_NAME)
    if os.path.exists(xdmf):
        script = os.path.join(run_dir, PARAVIEW_SCRIPT)
        lines.append(f"ParaView: {xdmf}" + (f" (picture at once: paraview --script={script})"
                                           if os.path.exists(script) else ""))
    pngs = sorted(glob.glob(os.path.join(run_dir, "*.png")))
    if pngs:
        lines.append("plots: " + ", ".join(os.path.basename(p) for p in pngs))
    series = sorted(glob.glob(os.path.join(run_dir, PICTURE_DIR, "*.png")))
    if series:
        lines.append(f"pictures: {len(series)} in {os.path.join(run_dir, PICTURE_DIR)}")
    return lines


def read_summary(run_dir):
    path = os.path.join(run_dir, "summary.json")
    if not os.path.isfile(path):
        raise SummaryError(f"no summary.json in {run_dir!r}: not a finished run folder "
                           f"(a run writes it at its end)")
    with open(path) as fh:
        return json.load(fh)


def summary_text(run_dir) -> str:
    run_dir = os.path.abspath(run_dir)
    s = read_summary(run_dir)
    head = (f"result: {s.get('scene', '?')}, {s.get('status', '?')} at t = {g3(s.get('t'), 's')} "
            f"({s.get('steps')} steps, {s.get('particles')} particles, {s.get('ranks')} rank"
            f"{'' if s.get('ranks') == 1 else 's'}, "
            f"wall {g3(s.get('wall_time_s'), 's')})")
    body = measured_lines(s.get("scene"), s.get("measured")) + [guard_line(s)] + memory_lines(s) + output_lines(run_dir)
    return "\n".join([head] + [f"  {ln}" for ln in body])


def is_gravity_scene(scene):
    return scene.momentum and any(g != 0.0 for g in scene.gravity)


def write_pictures(run_dir, every):
    """The final particle picture (``particles.png``) and, every ``every``-th snapshot, one in
    pictures/ -- all on the final picture's view and the series' colour range."""
    from .io.reader import open_run
    from .viz.pictures import picture_series
    n = len(open_run(run_dir))
    paths = picture_series(run_dir, [n - 1], run_dir, name=FINAL_PICTURE)
    if every > 0:
        paths += picture_series(run_dir, list(range(0, n, every)), os.path.join(run_dir, PICTURE_DIR))
    return paths


def end_of_run(run_dir, job, scene, log):
    """Rank 0 after the run: pictures of gravity scenes (output.plots), then the summary."""
    out = job["output"]
    if out["plots"] and is_gravity_scene(scene):
        try:
            write_pictures(run_dir, out.get("pictures", 0))
        except Exception as exc:                    # the run's data stay; say why there is no picture
            log.warn(f"particle pictures failed: {type(exc).__name__}: {exc}")
    try:
        log.info(summary_text(run_dir))
    except (SummaryError, OSError, ValueError) as exc:
        log.warn(f"no end-of-run summary: {exc}")
