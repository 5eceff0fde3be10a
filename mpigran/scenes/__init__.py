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
}


def setup_scene(job):
    kind = job["scene"]["kind"]
    if kind not in SCENES:
        raise NotImplementedError(
            f"[scene] kind '{kind}' is declared but has no implementation yet "
            f"(implemented: {', '.join(sorted(SCENES))})")
    return importlib.import_module(SCENES[kind]).setup(job)
