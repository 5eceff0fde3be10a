#!/usr/bin/env python
"""Micro-benchmark of pass 1 against a bare pair loop (issue 9), h/dx = 2.0, 100k particles, 1 core.

Prints: pass 1 as used (mpigran.physics.pairs.pass1), a variant with packed per-particle
inputs and accumulators (not adopted: -8 %), a bare loop over the same pairs (sqrt of r^2 and
two symmetric updates), and the cell-list search. Usage: .venv/bin/python scripts/bench_pass_variants.py
"""
import time, numpy as np, math
from numba import njit
from mpigran.neighbours import PairFinder
from mpigran.kernels import grad_factor as _grad_factor, kernel_constants
from mpigran.physics.pairs import pass1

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
def tm(f, r=7):
    f(); ts=[]
    for _ in range(r):
        t0=time.perf_counter(); f(); ts.append(time.perf_counter()-t0)
    return np.median(ts)*1e3
for rep in range(2):
    print("pass1 as used    %.1f ms" % tm(lambda: pass1(pi,pj,x,v,m,rho,h,n,A,Lt,G)))
    print("pack+packed    %.1f ms" % tm(lambda: (pack(x,v,m,rho,P), p1_packed(pi,pj,P,inv_h,fac,n,T))))
    print("bare r         %.1f ms" % tm(lambda: bare(pi,pj,x,n)))
    print("find           %.1f ms" % tm(lambda: pf.find(x,n,2*h)))
pass1(pi,pj,x,v,m,rho,h,n,A,Lt,G); pack(x,v,m,rho,P); p1_packed(pi,pj,P,inv_h,fac,n,T)
print("diff", abs(T[:,:4]-A.reshape(n,4)).max()/abs(A).max(), abs(T[:,8:]-G.reshape(n,4)).max()/abs(G).max())
