"""Scene registry: job ``[scene].kind`` -> module with ``setup(job) -> Scene``.

Modules are imported lazily so that a scene compiles only the kernels it calls.
"""
import importlib

SCENES = {
    "elastic_pulse": "mpigran.scenes.elastic_pulse",
    "simple_shear": "mpigran.scenes.element",
    "annular_shear": "mpigran.scenes.element",
    "column": "mpigran.scenes.layer",
    "incline": "mpigran.scenes.layer",
    "collapse": "mpigran.scenes.collapse",
    "drum": "mpigran.scenes.drum",
    "axisymmetric_collapse": "mpigran.scenes.axisymmetric",
    "geometry": "mpigran.scenes.geometry",
}


class SceneError(ValueError):
    """A job the schema accepts but whose geometry the scene cannot build (named key + problem)."""


def setup_scene(job):
    kind = job["scene"]["kind"]
    if kind not in SCENES:
        raise SceneError(f"[scene] kind '{kind}' is declared but has no implementation yet "
                         f"(implemented: {', '.join(sorted(SCENES))})")
    try:
        scene = importlib.import_module(SCENES[kind]).setup(job)
    except (ValueError, NotImplementedError) as exc:
        raise SceneError(str(exc)) from None
    return add_state_fields(scene, job)


def add_state_fields(scene, job):
    """The per-particle state the job's material and numerics add to a scene's own fields (a
    scene built outside ``setup_scene``, as the tests' block scene, calls this too)."""
    if scene.material == "granular" and job["material"]["intergranular_strain"]:
        # one more evolved state per particle (materials/intergranular.py), zero at the start
        scene.fields = [*scene.fields, "igs", "digs", "igs0"]
        scene.evolved = [*scene.evolved, "igs"]
        if job["material"]["igs_damping"] > 0.0 and job["material"]["igs_damping_cutoff"] > 0.0:
            # the damping stress low-passed: a Maxwell element (materials/intergranular.py)
            scene.fields = [*scene.fields, "sdamp", "dsdamp", "sdamp0"]
            scene.evolved = [*scene.evolved, "sdamp"]
    if job["numerics"]["wall_stick_stiffness"] > 0.0 and any(w.frictional for w in scene.walls):
        # the static friction's spring on Coulomb wall rows (physics/wall_friction.py, docs/walls.md §3.6)
        scene.fields = [*scene.fields, "wall_xi", "dwall_xi", "wall_xi0"]
        scene.evolved = [*scene.evolved, "wall_xi"]
    if scene.material == "granular" and scene.momentum and job["numerics"]["delta_stress"] > 0.0:
        # the stress diffusion's gradient and its flag, ghosts included (physics/stress_diffusion.py)
        scene.fields = [*scene.fields, "grad_sigma_h", "sdiff_ok"]
    return scene
