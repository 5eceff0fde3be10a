#!/usr/bin/env python
"""Micro-benchmark of pass 1 against a bare pair loop (issue 9), h/dx = 2.0, 100k particles, 1 core.

Prints: pass 1 and the momentum pass as used (mpigran.physics.pairs), a variant with packed
per-particle inputs and accumulators (not adopted: -8 %), a full list per row (CSR, both
directions, neighbours ascending) with gather-only sums and Numba's reassoc/contract/nsz
fastmath flags for pass 1 and the momentum pass (issue 19 item 5; session 9, a noisy host,
minimum of 15 calls, two repetitions: pass 1 68.1 -> 52.6 and 68.8 -> 89.5 ms, momentum
59.6 -> 84.1 and 62.7 -> 85.5 ms: the momentum pass loses what pass 1 gains, so it was not
adopted; results equal to 1.2e-15), a bare loop over the same
pairs (sqrt of r^2 and two symmetric updates), and the cell-list search. Minimum and
median of 15 calls each. Usage: .venv/bin/python scripts/bench_pass_variants.py
"""
import time, numpy as np, math
from numba import njit
from mpigran.neighbours import PairFinder
from mpigran.kernels import grad_factor as _grad_factor, kernel_constants
from mpigran.physics.pairs import momentum, pass1
from mpigran.physics.viscosity import monaghan_pi

FM = {"reassoc", "contract", "nsz"}      # no nnan/ninf: the guards' NaN checks stay meaningful


@njit(cache=False, fastmath=FM)
def p1_csr(start, nbr, x, v, m, vol, inv_h, fac, A, Lt, G):
    for i in range(start.shape[0] - 1):
        xi0 = x[i, 0]; xi1 = x[i, 1]; vi0 = v[i, 0]; vi1 = v[i, 1]
        a00 = a01 = a11 = 0.0
        l00 = l01 = l10 = l11 = 0.0
        g00 = g01 = g10 = g11 = 0.0
        for k in range(start[i], start[i + 1]):
            j = nbr[k]
            dx0 = x[j, 0] - xi0; dx1 = x[j, 1] - xi1
            f = _grad_factor(dx0 * dx0 + dx1 * dx1, inv_h, fac)
            gx = -f * dx0; gz = -f * dx1
            dv0 = v[j, 0] - vi0; dv1 = v[j, 1] - vi1
            vj = vol[j]; mj = m[j]
            a00 += vj * dx0 * gx; a01 += vj * dx0 * gz; a11 += vj * dx1 * gz   # A is symmetric
            l00 += vj * dv0 * gx; l01 += vj * dv0 * gz; l10 += vj * dv1 * gx; l11 += vj * dv1 * gz
            g00 -= mj * dv0 * gx; g01 -= mj * dv0 * gz; g10 -= mj * dv1 * gx; g11 -= mj * dv1 * gz
        A[i, 0, 0] = a00; A[i, 0, 1] = a01; A[i, 1, 0] = a01; A[i, 1, 1] = a11
        Lt[i, 0, 0] = l00; Lt[i, 0, 1] = l01; Lt[i, 1, 0] = l10; Lt[i, 1, 1] = l11
        G[i, 0, 0] = g00; G[i, 0, 1] = g01; G[i, 1, 0] = g10; G[i, 1, 1] = g11


@njit(cache=False, fastmath=FM)
def mom_csr(start, nbr, x, v, m, rho, sigma, c, h, alpha, beta, inv_h, fac, dv):
    eps_h2 = 0.01 * h * h
    for i in range(start.shape[0] - 1):
        ri2 = 1.0 / (rho[i] * rho[i])
        sxx = sigma[i, 0] * ri2; sxz = sigma[i, 4] * ri2; szz = sigma[i, 2] * ri2
        f0i = 0.0; f1i = 0.0
        for k in range(start[i], start[i + 1]):
            j = nbr[k]
            d0 = x[i, 0] - x[j, 0]; d1 = x[i, 1] - x[j, 1]
            r2 = d0 * d0 + d1 * d1
            f = _grad_factor(r2, inv_h, fac)
            vx = (v[i, 0] - v[j, 0]) * d0 + (v[i, 1] - v[j, 1]) * d1
            pij = monaghan_pi(vx, r2, rho[i], rho[j], c, h, alpha, beta, eps_h2)
            rj2 = 1.0 / (rho[j] * rho[j])
            txx = sxx + sigma[j, 0] * rj2 - pij
            txz = sxz + sigma[j, 4] * rj2
            tzz = szz + sigma[j, 2] * rj2 - pij
            f0i += m[j] * f * (txx * d0 + txz * d1)
            f1i += m[j] * f * (txz * d0 + tzz * d1)
        dv[i, 0] = f0i; dv[i, 1] = f1i


def full_csr(pi, pj, n):
    """Both directions of the half list as rows' neighbour lists (start [n + 1], nbr [2 pairs])."""
    ii = np.concatenate([pi, pj]); jj = np.concatenate([pj, pi])
    o = np.lexsort((jj, ii))
    return np.searchsorted(ii[o], np.arange(n + 1)).astype(np.int64), jj[o].astype(np.int32)

@njit(cache=False, fastmath=False)
def pack(x, v, m, rho, out):
    for i in range(x.shape[0]):
        out[i,0]=x[i,0]; out[i,1]=x[i,1]; out[i,2]=v[i,0]; out[i,3]=v[i,1]; out[i,4]=m[i]/rho[i]; out[i,5]=m[i]

@njit(cache=False, fastmath=False)
def p1_packed(pi, pj, P, inv_h, fac, n_owned, T):
    T[:] = 0.0
    npair = pi.shape[0]
    cur = -1
    a00 = a01 = a10 = a11 = 0.0
    l00 = l01 = l10 = l11 = 0.0
    g00 = g01 = g10 = g11 = 0.0
    for k in range(npair + 1):
        i = pi[k] if k < npair else -2
        if i != cur:
            if cur >= 0:
                T[cur,0]+=a00; T[cur,1]+=a01; T[cur,2]+=a10; T[cur,3]+=a11
                T[cur,4]+=l00; T[cur,5]+=l01; T[cur,6]+=l10; T[cur,7]+=l11
                T[cur,8]+=g00; T[cur,9]+=g01; T[cur,10]+=g10; T[cur,11]+=g11
            if k == npair:
                break
            cur = i
            a00 = a01 = a10 = a11 = 0.0
            l00 = l01 = l10 = l11 = 0.0
            g00 = g01 = g10 = g11 = 0.0
            xi0 = P[i,0]; xi1 = P[i,1]; vi0 = P[i,2]; vi1 = P[i,3]; voli = P[i,4]; mi = P[i,5]
        j = pj[k]
        dx0 = P[j,0] - xi0
        dx1 = P[j,1] - xi1
        f = _grad_factor(dx0*dx0+dx1*dx1, inv_h, fac)
        gx = -f*dx0; gz = -f*dx1
        dv0 = P[j,2] - vi0
        dv1 = P[j,3] - vi1
        p00 = dx0 * gx; p01 = dx0 * gz; p10 = dx1 * gx; p11 = dx1 * gz
        q00 = dv0 * gx; q01 = dv0 * gz; q10 = dv1 * gx; q11 = dv1 * gz
        vj = P[j,4]; mj = P[j,5]
        a00 += vj * p00; a01 += vj * p01; a10 += vj * p10; a11 += vj * p11
        l00 += vj * q00; l01 += vj * q01; l10 += vj * q10; l11 += vj * q11
        g00 -= mj * q00; g01 -= mj * q01; g10 -= mj * q10; g11 -= mj * q11
        if j < n_owned:
            T[j,0]+=voli*p00; T[j,1]+=voli*p01; T[j,2]+=voli*p10; T[j,3]+=voli*p11
            T[j,4]+=voli*q00; T[j,5]+=voli*q01; T[j,6]+=voli*q10; T[j,7]+=voli*q11
            T[j,8]-=mi*q00; T[j,9]-=mi*q01; T[j,10]-=mi*q10; T[j,11]-=mi*q11

@njit(cache=False, fastmath=False)
def bare(pi, pj, x, n):
    s = np.zeros(n)
    for k in range(pi.shape[0]):
        i = pi[k]; j = pj[k]
        d0 = x[i,0]-x[j,0]; d1 = x[i,1]-x[j,1]
        r = math.sqrt(d0*d0+d1*d1)
        s[i] += r
        if j < n: s[j] += r
    return s

rng = np.random.default_rng(0)
side = 316; dx = 0.001; h = 2.0*dx
k = np.arange(side)*dx
x = np.stack(np.meshgrid(k,k,indexing="ij"),-1).reshape(-1,2) + rng.uniform(-0.05,0.05,(side*side,2))*dx
pf = PairFinder(2); o = pf.cell_order(x, 2*h); x = np.ascontiguousarray(x[o]); n=len(x)
v = rng.normal(size=(n,2))*0.01; rho = np.full(n,1500.0); m = rho*dx*dx
pi, pj = pf.find(x, n, 2*h); print("pairs/particle", len(pi)/n)
A = np.empty((n,2,2)); Lt=np.empty_like(A); G=np.empty_like(A); T = np.empty((n,12)); P = np.empty((n,6))
inv_h, fac = kernel_constants(h, 2)
def tm(f, r=15):
    f(); ts=[]
    for _ in range(r):
        t0=time.perf_counter(); f(); ts.append(time.perf_counter()-t0)
    return "%.1f / %.1f" % (np.min(ts)*1e3, np.median(ts)*1e3)
start, nbr = full_csr(pi, pj, n); vol = m / rho
sig = np.zeros((n, 6)); sig[:, [0, 2]] = -1e3 * (1.0 + 0.1 * rng.normal(size=(n, 2))); sig[:, 4] = 50.0
dv_h = np.zeros((n, 2)); dv_f = np.zeros((n, 2)); A2 = np.empty_like(A); L2 = np.empty_like(A); G2 = np.empty_like(A)
for rep in range(2):
    print("ms, minimum / median of 15")
    print("pass1 as used    %s" % tm(lambda: pass1(pi,pj,x,v,m,rho,h,n,A,Lt,G)))
    print("pass1 full CSR   %s" % tm(lambda: p1_csr(start,nbr,x,v,m,vol,inv_h,fac,A2,L2,G2)))
    print("momentum as used %s" % tm(lambda: momentum(pi,pj,x,v,m,rho,sig,40.0,h,0.1,0.0,n,dv_h)))
    print("momentum CSR     %s" % tm(lambda: mom_csr(start,nbr,x,v,m,rho,sig,40.0,h,0.1,0.0,inv_h,fac,dv_f)))
    print("pack+packed      %s" % tm(lambda: (pack(x,v,m,rho,P), p1_packed(pi,pj,P,inv_h,fac,n,T))))
    print("bare r           %s" % tm(lambda: bare(pi,pj,x,n)))
    print("find             %s" % tm(lambda: pf.find(x,n,2*h)))
pass1(pi,pj,x,v,m,rho,h,n,A,Lt,G); pack(x,v,m,rho,P); p1_packed(pi,pj,P,inv_h,fac,n,T)
print("diff", abs(T[:,:4]-A.reshape(n,4)).max()/abs(A).max(), abs(T[:,8:]-G.reshape(n,4)).max()/abs(G).max())
print("CSR vs as used: A %.1e  L %.1e  G %.1e  dv %.1e (relative to the largest entry)" % (
    abs(A2-A).max()/abs(A).max(), abs(L2-Lt).max()/abs(Lt).max(), abs(G2-G).max()/abs(G).max(),
    abs(dv_f-dv_h).max()/abs(dv_h).max()))
