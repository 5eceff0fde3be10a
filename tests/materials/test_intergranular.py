"""Intergranular strain (materials/intergranular.py, docs/rest_state.md)."""
import os
import subprocess
import sys

import numpy as np
import pytest

from mpigran.jobfile.load import load_job
from mpigran.materials.hypoplastic import hypoplastic_rate
from mpigran.materials.intergranular import clip_intergranular, igs_rate
from mpigran.materials.params import pack

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _mat(igs=True):
    return load_job(os.path.join(ROOT, "jobs", "column.toml"),
                    [f"material.intergranular_strain={'true' if igs else 'false'}"])["material"]


def _state():
    T = np.diag([-141.6, -141.6, -283.2])
    T[0, 2] = T[2, 0] = 20.0
    L = np.array([[0.3, 0.0, 1.0], [0.0, 0.0, 0.0], [-0.2, 0.0, -0.5]])
    return T, L


def test_saturated_monotonic_loading_is_plain_hypoplasticity():
    # rho = 1 and delta along D: eq. 3 exactly (steady flow unchanged)
    mat = _mat()
    prm = pack(mat)
    T, L = _state()
    D = 0.5 * (L + L.T)
    h = mat["igs_R"] * D / np.linalg.norm(D)
    ref, out, dh = np.zeros((3, 3)), np.zeros((3, 3)), np.zeros((3, 3))
    hypoplastic_rate(T, L, 0.8966, prm, ref)
    igs_rate(T, L, 0.8966, prm, h, out, dh)
    assert np.allclose(out, ref, rtol=1e-12, atol=1e-12 * np.abs(ref).max())
    # saturated: delta does not grow along D (only the spin rotates it)
    W = 0.5 * (L - L.T)
    assert np.allclose(dh, W @ h - h @ W, atol=1e-12 * mat["igs_R"])


def test_reversal_is_hypoelastic_m_R_L():
    mat = _mat()
    prm = pack(mat)
    T, L = _state()
    L = 0.5 * (L + L.T)                       # no spin
    D = L
    h = -mat["igs_R"] * D / np.linalg.norm(D)  # full reversal
    out, dh = np.zeros((3, 3)), np.zeros((3, 3))
    igs_rate(T, L, 0.8966, prm, h, out, dh)
    trT = np.trace(T)
    lin = prm[0] * trT * D + prm[1] * np.trace(T @ D) / trT * T     # L:D of eq. 3
    assert np.allclose(out, mat["igs_m_R"] * lin, rtol=1e-12, atol=1e-12 * np.abs(lin).max())
    assert np.allclose(dh, D)


def test_small_cycles_do_not_ratchet():
    # scripts/ratchet_element.py: plain eq. 3 compacts by ~3.5 gamma_a per shear cycle;
    # with intergranular strain a cycle below R is (nearly) elastic.
    cmd = [sys.executable, os.path.join(ROOT, "scripts", "ratchet_element.py"), "--cycles", "3"]
    plain = subprocess.run(cmd, capture_output=True, text=True, check=True, cwd=ROOT).stdout
    igs = subprocess.run(cmd + ["--set", "intergranular_strain=true"], capture_output=True, text=True,
                         check=True, cwd=ROOT).stdout

    def per_cycle(text, mode, amp):
        for line in text.splitlines():
            tok = line.split()
            if tok[:3] == [mode, "amp", amp + ":"]:
                return float(line.split("last")[1].split()[0])
        raise AssertionError(f"no {mode} {amp} line in:\n{text}")

    for mode, amp in (("shear", "1.0e-05"), ("oedometric", "1.0e-02")):
        de_plain, de_igs = per_cycle(plain, mode, amp), per_cycle(igs, mode, amp)
        assert de_plain < -1e-5                       # the model's own ratchet: compaction
        assert abs(de_igs) < 1e-3 * abs(de_plain)


def test_clip_keeps_norm_at_most_R():
    igs = np.array([[2e-4, 0, 0, 0, 0, 0], [0, 0, 5e-5, 0, 0, 0], [0, 0, 0, 0, 1e-4, 0]])
    n = clip_intergranular(igs, 1e-4)
    assert n == 2
    norm = np.sqrt((igs[:, :3] ** 2).sum(1) + 2 * (igs[:, 3:] ** 2).sum(1))
    assert np.all(norm <= 1e-4 * (1 + 1e-12))
    assert igs[1, 2] == 5e-5


def test_off_by_default_and_checked():
    mat = load_job(os.path.join(ROOT, "jobs", "simple_shear_e0890.toml"))["material"]
    assert mat["intergranular_strain"] is False      # element tests run plain eq. 3
    from mpigran.jobfile.validate import JobError
    with pytest.raises(JobError, match="igs_m_R"):
        load_job(os.path.join(ROOT, "jobs", "column.toml"),
                 ["material.intergranular_strain=true", "material.igs_m_T=2", "material.igs_m_R=1.5"])
