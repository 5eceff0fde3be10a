#!/usr/bin/env python
"""Micro-benchmark of the one-rank SPH pair machinery (GitHub issue 9).

Times, on a jittered 2-D lattice block at h = 1.3 dx: the cell list + half
pair list, pair_kernel, pass1, renormalise + finish_pass1, and momentum.
Median of >= 5 repetitions after a warm-up (Numba compile excluded); prints
pair interactions/s and particle-passes/s (owned particles / pass time),
single core. Usage: bench_pairs.py [--big] [--reps N] [--dim 2|3]
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from mpigran.neighbours import PairFinder
from mpigran.physics.pairs import finish_pass1, momentum, pair_kernel, pass1
from mpigran.physics.renormalisation import COND_MAX, DET_MIN, renormalise


def lattice(n_target, dim, dx, rng):
    side = int(round(n_target ** (1.0 / dim)))
    k = np.arange(side) * dx
    x = np.stack(np.meshgrid(*([k] * dim), indexing="ij"), -1).reshape(-1, dim)
    return np.ascontiguousarray(x + rng.uniform(-0.05, 0.05, x.shape) * dx)


def timed(fn, reps):
    fn()                                   # warm-up (compile, caches)
    ts = []
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return float(np.median(ts))


def bench(n_target, dim, reps):
    rng = np.random.default_rng(0)
    dx = 0.001
    h = 1.3 * dx
    x = lattice(n_target, dim, dx, rng)
    n = len(x)
    pf = PairFinder(dim)
    order = pf.cell_order(x, 2 * h)        # locality, as the simulation does
    x = np.ascontiguousarray(x[order])
    v = rng.normal(size=(n, dim)) * 0.01
    rho = np.full(n, 1500.0)
    m = rho * dx**dim
    sig = rng.normal(size=(n, 6)) * 100.0
    pi, pj = pf.find(x, n, 2 * h)
    npair = len(pi)
    w = np.empty(npair)
    gw = np.empty((npair, dim))
    A = np.empty((n, dim, dim))
    Lt, G, M = np.empty_like(A), np.empty_like(A), np.empty_like(A)
    fb = np.zeros(n, np.int8)
    L33 = np.empty((n, 3, 3))
    drho = np.empty(n)
    dv = np.empty((n, dim))

    def renorm():
        renormalise(A, DET_MIN, COND_MAX, M, fb)
        finish_pass1(Lt, G, M, L33, drho)

    stages = {
        "find_pairs": lambda: pf.find(x, n, 2 * h),
        "pair_kernel": lambda: pair_kernel(x, pi, pj, h, dim, out=(w, gw)),
        "pass1": lambda: pass1(pi, pj, x, v, m, rho, h, n, A, Lt, G),
        "renorm+finish": renorm,
        "momentum": lambda: momentum(pi, pj, x, v, m, rho, sig, 80.0, h, 0.01, 0.0, n, dv),
    }
    print(f"\nN = {n} ({dim}-D), half pairs = {npair} ({npair / n:.2f} per particle), "
          f"median of {reps}")
    print(f"{'stage':>14} {'time [ms]':>10} {'Mpair/s':>9} {'Mparticle-pass/s':>17}")
    total = 0.0
    for name, fn in stages.items():
        t = timed(fn, reps)
        total += t
        print(f"{name:>14} {t * 1e3:10.2f} {npair / t / 1e6:9.1f} {n / t / 1e6:17.2f}")
    print(f"{'total':>14} {total * 1e3:10.2f} {npair / total / 1e6:9.1f} {n / total / 1e6:17.2f}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--big", action="store_true", help="also N = 1M")
    ap.add_argument("--reps", type=int, default=5)
    ap.add_argument("--dim", type=int, default=2, choices=(2, 3))
    a = ap.parse_args()
    sizes = [10_000, 100_000] + ([1_000_000] if a.big else [])
    for n in sizes:
        bench(n, a.dim, max(a.reps, 5))


if __name__ == "__main__":
    main()
