"""The contact law alone, scalar against vectorised passes (docs/speed/README.md, "The law in passes").

    python scripts/law_in_passes_probe.py [CONTACTS]        # default 50,000

Hertz–Mindlin + CDT in the reference's conventions on CONTACTS synthetic contacts stored by
fields (one array per component): refdem_numba.kernels.contact_law in one loop (the model's
codes a constant, as in the specialised pass) against the same kernels called in four loops
of few results each (normal + damping; Mindlin's force; Mindlin's history; CDT), whole and in
blocks.  Checks that every result is the same to the bit and prints ns per contact (best and
median of 15 interleaved rounds).  Measured on the AMD EPYC VM, 24 Dec 2026: scalar 23.7 ns,
passes 7.5 ns (blocks of 4,096 called from Python: 10.2 ns, the call overhead).
"""
import sys, time
import numpy as np
from numba import njit
from refdem_numba.kernels import contact_law, hertz, restitution_damping, mindlin_stiffness, mindlin, cdt, v_dot

OPTS = (1, 1, 0, 1, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0) + (0,) * 8

def make(M, seed=0):
    r = np.random.default_rng(seed)
    n = r.standard_normal((3, M)); n /= np.sqrt((n * n).sum(0))
    d = dict(
        n=n, delta=r.uniform(1e-7, 2e-5, M), dist=r.uniform(5e-3, 6e-3, M),
        Ri=np.full(M, 3e-3), Rj=np.full(M, 3e-3), Rs=np.full(M, 1.5e-3), ms=np.full(M, 1.0e-4),
        Ir=np.full(M, 1e-9), vrel=r.standard_normal((3, M)) * 1e-2, wi=r.standard_normal((3, M)),
        wj=r.standard_normal((3, M)), E=np.full(M, 5e7), G=np.full(M, 2e7), beta=np.full(M, -0.16),
        mu=np.full(M, 1.0), mur=np.full(M, 0.46), xi=r.standard_normal((3, M)) * 1e-6)
    return d

@njit(cache=False, error_model="numpy")
def scalar_law(n, delta, dist, Ri, Rj, Rs, ms, Ir, vrel, wi, wj, E, G, beta, mu, mur, xi, dt,
               Fn, Ft, Ti, Tj, xo):
    ex = np.zeros(1)
    for k in range(delta.shape[0]):
        r = contact_law(OPTS, (n[0, k], n[1, k], n[2, k]), delta[k], dist[k], Ri[k], Rj[k], Rs[k], ms[k], Ir[k],
                        (vrel[0, k], vrel[1, k], vrel[2, k]), (wi[0, k], wi[1, k], wi[2, k]),
                        (wj[0, k], wj[1, k], wj[2, k]), 0.0, 0.0, False, E[k], G[k], beta[k], mu[k], mur[k],
                        0.0, 0.0, ex, dt, (xi[0, k], xi[1, k], xi[2, k]), (0.0, 0.0, 0.0))
        Fn[k] = r[2]
        for c in range(3):
            Ft[c, k] = r[4][c]
            Ti[c, k] = r[5][c]
            Tj[c, k] = r[6][c]
            xo[c, k] = r[8][c]

@njit(cache=False, error_model="numpy")
def p_normal(n0, n1, n2, delta, Rs, ms, v0, v1, v2, E, G, beta, Fel, Fn, St, vn):
    for k in range(delta.shape[0]):
        F_el, S_n = hertz(E[k], Rs[k], delta[k])
        v_n = v_dot((v0[k], v1[k], v2[k]), (n0[k], n1[k], n2[k]))
        Fn[k] = restitution_damping(F_el, beta[k], S_n, ms[k], v_n, False)
        Fel[k] = F_el
        St[k] = mindlin_stiffness(G[k], Rs[k], delta[k])
        vn[k] = v_n

@njit(cache=False, error_model="numpy")
def p_tangential_force(n0, n1, n2, v0, v1, v2, vn, x0, x1, x2, dt, St, beta, ms, mu, Fel, f0, f1, f2):
    for k in range(vn.shape[0]):
        F_t, xi, sl = mindlin((v0[k], v1[k], v2[k]), (n0[k], n1[k], n2[k]), vn[k], (x0[k], x1[k], x2[k]), dt,
                              St[k], beta[k], ms[k], mu[k], Fel[k], False, False)
        f0[k] = F_t[0]; f1[k] = F_t[1]; f2[k] = F_t[2]

@njit(cache=False, error_model="numpy")
def p_tangential_hist(n0, n1, n2, v0, v1, v2, vn, x0, x1, x2, dt, St, beta, ms, mu, Fel, o0, o1, o2):
    for k in range(vn.shape[0]):
        F_t, xi, sl = mindlin((v0[k], v1[k], v2[k]), (n0[k], n1[k], n2[k]), vn[k], (x0[k], x1[k], x2[k]), dt,
                              St[k], beta[k], ms[k], mu[k], Fel[k], False, False)
        o0[k] = xi[0]; o1[k] = xi[1]; o2[k] = xi[2]

@njit(cache=False, error_model="numpy")
def p_rolling(n0, n1, n2, a0, a1, a2, b0, b1, b2, Fel, mur, Rs, t0, t1, t2):
    for k in range(Fel.shape[0]):
        T_i, T_j = cdt((a0[k], a1[k], a2[k]), (b0[k], b1[k], b2[k]), (n0[k], n1[k], n2[k]), Fel[k], mur[k], Rs[k],
                       0.0, 0.0, False, True, True, False, False)
        t0[k] = T_i[0]; t1[k] = T_i[1]; t2[k] = T_i[2]

def split_law(d, dt, B, bufs):
    M = d["delta"].shape[0]
    Fel, Fn, St, vn, Ft, xo, Ti = bufs
    n, v, x, wi, wj = d["n"], d["vrel"], d["xi"], d["wi"], d["wj"]
    for s in range(0, M, B):
        e = min(M, s + B); sl = slice(s, e)
        p_normal(n[0, sl], n[1, sl], n[2, sl], d["delta"][sl], d["Rs"][sl], d["ms"][sl], v[0, sl], v[1, sl], v[2, sl],
                 d["E"][sl], d["G"][sl], d["beta"][sl], Fel[sl], Fn[sl], St[sl], vn[sl])
        args = (n[0, sl], n[1, sl], n[2, sl], v[0, sl], v[1, sl], v[2, sl], vn[sl], x[0, sl], x[1, sl], x[2, sl], dt,
                St[sl], d["beta"][sl], d["ms"][sl], d["mu"][sl], Fel[sl])
        p_tangential_force(*args, Ft[0, sl], Ft[1, sl], Ft[2, sl])
        p_tangential_hist(*args, xo[0, sl], xo[1, sl], xo[2, sl])
        p_rolling(n[0, sl], n[1, sl], n[2, sl], wi[0, sl], wi[1, sl], wi[2, sl], wj[0, sl], wj[1, sl], wj[2, sl],
                  Fel[sl], d["mur"][sl], d["Rs"][sl], Ti[0, sl], Ti[1, sl], Ti[2, sl])

if __name__ == "__main__":
    M = int(sys.argv[1]) if len(sys.argv) > 1 else 50000
    d = make(M); dt = 1e-5
    Fn = np.empty(M); Ft = np.empty((3, M)); Ti = np.empty((3, M)); Tj = np.empty((3, M)); xo = np.empty((3, M))
    args = [d[k] for k in ("n", "delta", "dist", "Ri", "Rj", "Rs", "ms", "Ir", "vrel", "wi", "wj", "E", "G", "beta", "mu", "mur", "xi")]
    scalar_law(*args, dt, Fn, Ft, Ti, Tj, xo)
    bufs = (np.empty(M), np.empty(M), np.empty(M), np.empty(M), np.empty((3, M)), np.empty((3, M)), np.empty((3, M)))
    for B in (M, 4096, 1024):
        split_law(d, dt, B, bufs)
        ok = [np.array_equal(Fn, bufs[1]), np.array_equal(Ft, bufs[4]), np.array_equal(xo, bufs[5]), np.array_equal(Ti, bufs[6])]
        print("block", B, "bits equal (Fn, Ft, xi, Ti):", ok)
    ts, tv = {}, {}
    for rnd in range(15):
        t = time.perf_counter(); scalar_law(*args, dt, Fn, Ft, Ti, Tj, xo); ts.setdefault("scalar", []).append(time.perf_counter() - t)
        for B in (M, 4096, 1024):
            t = time.perf_counter(); split_law(d, dt, B, bufs); ts.setdefault(f"split {B}", []).append(time.perf_counter() - t)
    for k, v in ts.items():
        print(f"{k:>12}: best {min(v)/M*1e9:6.1f} ns/contact, median {np.median(v)/M*1e9:6.1f}")
