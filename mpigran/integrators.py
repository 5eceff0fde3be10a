"""Time integrators as data: a registry of two-stage explicit schemes.

Each evolved field phi has a rate field F (``EVOLVED`` pairs); a scheme is a
short table of stage updates expressed on (phi^n, F_1, F_2). Both schemes
here use two rate evaluations per step and are second order:

* ``predictor_corrector`` (docs/method/time_stepping.md §1, Monaghan / SPHysics):
      phi*     = phi^n + dt/2 F(phi^n)
      phi**    = phi^n + dt/2 F(phi*)
      phi^n+1  = 2 phi** - phi^n   (= phi^n + dt F(phi*): the midpoint rule)
* ``heun``: Heun's trapezoidal rule (explicit RK2): phi* = phi^n + dt F(phi^n),
  phi^n+1 = phi^n + dt/2 (F(phi^n) + F(phi*)). Its old job name
  ``kick_drift_kick`` (``DEPRECATED``) still runs it, with a warning: a true
  one-evaluation leapfrog is not second order here because the stress and
  density rates depend on v itself (documented in docs/numerics.md).

The step function receives ``evaluate(t)`` which fills the rate fields of
the owned particles for the current state, and ``after_stage(t)`` which
applies the guards (tension cut-off, void-ratio cap) and imposed motions.
"""
from __future__ import annotations

# evolved field -> (rate field, saved copy at t^n)
EVOLVED = {
    "x": ("v", "x0"),
    "v": ("dv", "v0"),
    "rho": ("drho", "rho0"),
    "sigma_h": ("dsigma_h", "sigma_h0"),
    "igs": ("digs", "igs0"),          # intergranular strain, when the material has it
    "sdamp": ("dsdamp", "sdamp0"),    # low-passed small-strain damping stress (igs_damping_cutoff)
    "wall_xi": ("dwall_xi", "wall_xi0"),  # stick displacement of Coulomb wall rows (wall_stick_stiffness)
}


def evolved_fields(p, fields):
    """The subset of EVOLVED that this particle set integrates, in EVOLVED order
    (x before v: the predictor-corrector updates x from v before v changes)."""
    return [f for f in EVOLVED if f in fields and p.has(f)]


def _save(p, fields):
    for f in fields:
        _, saved = EVOLVED[f]
        p.owned(saved)[...] = p.owned(f)


def _axpy_from_saved(p, fields, a, rates):
    """phi = phi^n + a * F for every owned particle.

    Particles whose field is prescribed (walls, imposed velocity) get zero
    rates from the scene or are overwritten in ``after_stage``.
    """
    from numpy import add, multiply   # here: this module stays importable without numpy (jobfile)
    for f in fields:
        phi = p.owned(f)
        multiply(rates[f], a, out=phi)           # two passes, no temporaries
        add(phi, p.owned(EVOLVED[f][1]), out=phi)


def step_predictor_corrector(p, fields, dt, t, evaluate, after_stage):
    _save(p, fields)
    evaluate(t)
    _axpy_from_saved(p, fields, 0.5 * dt, _rates(p, fields))
    after_stage(t + 0.5 * dt)
    evaluate(t + 0.5 * dt)
    _axpy_from_saved(p, fields, dt, _rates(p, fields))
    after_stage(t + dt)


def step_heun(p, fields, dt, t, evaluate, after_stage):
    _save(p, fields)
    evaluate(t)
    F1 = _rate_copies(p, fields)
    _axpy_from_saved(p, fields, dt, F1)
    after_stage(t + dt)
    evaluate(t + dt)
    F2 = _rate_copies(p, fields)
    for f in fields:
        F2[f] += F1[f]
    _axpy_from_saved(p, fields, 0.5 * dt, F2)
    after_stage(t + dt)


def _rates(p, fields):
    # Views, no copies: the only rate that an update overwrites is v (the rate of
    # x), and ``fields`` lists x before v, so x is advanced with the evaluated v.
    if "v" in fields and "x" in fields and fields.index("x") > fields.index("v"):
        raise ValueError("integrate x before v (see evolved_fields)")
    return {f: p.owned(EVOLVED[f][0]) for f in fields}


def _rate_copies(p, fields):
    # The rate of x is v, which the same update overwrites: take copies of
    # all rates so every field is advanced with rates of one state.
    return {f: p.owned(EVOLVED[f][0]).copy() for f in fields}


# Old job names -> the scheme they run (the job loader warns about them).
DEPRECATED = {"kick_drift_kick": "heun"}

SCHEMES = {
    "predictor_corrector": step_predictor_corrector,
    "heun": step_heun,
}
SCHEMES.update({old: SCHEMES[new] for old, new in DEPRECATED.items()})

# Largest fraction of dt by which positions move between the evaluations of a
# step (x* = x^n + a dt v^n): sizes the pair-list skin of a step.
STAGE_SHIFT = {
    "predictor_corrector": 0.5,
    "heun": 1.0,
}
STAGE_SHIFT.update({old: STAGE_SHIFT[new] for old, new in DEPRECATED.items()})


def get_scheme(name):
    try:
        return SCHEMES[name]
    except KeyError:
        raise ValueError(f"unknown integrator '{name}' (known: {', '.join(SCHEMES)})") from None
