"""The numba force pass alone, in its three forms, on the same states (issue 12, item 1).

    python scripts/force_pass_forms.py bed 10000          # the bench bed (refdem/app/bench.py)
    python scripts/force_pass_forms.py drum 0.8           # a 6 mm experiment at t = 0.8 s
    python scripts/force_pass_forms.py funnel 1.0         # (drum, funnel, lifted-cylinder)

A run is made with the row-by-row specialised pass; its last call's arguments are kept and
each form — the generic pass (the model's codes an argument), the specialised pass row by
row, and the specialised pass with its law in passes (refdem_numba.loop) — is called on
fresh copies of them, interleaved, ``--reps`` times; the outputs of every form are checked
equal to the bit.  Prints ns per Verlet row and per touching row (best and median), and
what the rows' contact tests alone cost (the pair test |d|² < (R_i + R_j)² over every pair
row, the wall geometry over every wall row): what a row that does not touch costs at least.
One thread; the machine should be idle.
"""
from __future__ import annotations

import argparse
import time

import numpy as np


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scene", choices=["bed", "drum", "funnel", "lifted-cylinder"])
    ap.add_argument("size", type=float, help="bed: spheres; an experiment: the simulated time (s) to stop at")
    ap.add_argument("--reps", type=int, default=60)
    ap.add_argument("--model", choices=["native", "liggghts"], default="native",
                    help="the bed's contact model (an experiment uses its own)")
    a = ap.parse_args(argv)

    import refdem_numba.backend as nb
    import refdem_numba.loop as L

    be = nb.NumbaBackend(workers=1)
    if a.scene == "bed":
        from refdem.app.bench import bed_simulation
        from refdem.contact.model import ContactModel

        model = ContactModel.liggghts(rolling="cdt") if a.model == "liggghts" else nb.NumbaBackend.native_model(rolling="cdt")
        sim, seed = bed_simulation(int(a.size), steps=150, model=model), 0
    else:
        from refdem.app.speed_e2e import _simulation, make_experiment

        ex, _ = make_experiment(a.scene, 0.006, 0.08, 20.0)
        sim, seed = _simulation(ex, be, 1, a.size), 1
    codes = tuple(int(v) for v in nb.encode_model(sim.model))
    passes = L.specialised_contact_forces(codes, True, in_passes=True)
    forms = {"generic": L.PARALLEL.contact_forces,
             "rows": L.specialised_contact_forces(codes, True, in_passes=False),
             "passes": lambda *args: passes(*args, 0, L.no_blocks())}   # phase 0: the rows in order
    kept = {}

    def spy(*args):
        kept["args"] = args[:27]          # the row form's arguments
        return forms["rows"](*args[:27])

    for in_passes in (True, False):
        nb._special[(codes, in_passes)] = spy
    nb.SPECIALISE_ABOVE = 0
    be.run(sim, seed=seed, progress=False)
    args = kept["args"]

    def fresh():
        return [v.copy() if isinstance(v, np.ndarray) else v for v in args]

    outs = {}
    for name, f in forms.items():
        c = fresh()
        outs[name] = (f(*c), c)
    n_touch = outs["generic"][0]
    for name, (n, c) in outs.items():
        assert n == n_touch, name
        for u, w in zip(outs["generic"][1], c):
            if isinstance(u, np.ndarray):
                assert np.array_equal(u, w, equal_nan=True), f"{name} differs from the generic pass"
    rows = args[6].shape[0] + args[8].shape[0]
    print(f"{a.scene} {a.size:g}: {args[0].shape[0]} spheres, {rows} rows ({args[6].shape[0]} pairs, "
          f"{args[8].shape[0]} wall), {n_touch} touching ({n_touch / rows:.0%}); every form the same bits")
    times = {name: [] for name in forms}
    for _ in range(a.reps):
        for name, f in forms.items():
            c = fresh()
            t = time.perf_counter()
            f(*c)
            times[name].append(time.perf_counter() - t)
    for name, v in times.items():
        best, med = min(v), float(np.median(v))
        print(f"  {name:>8}: best {best * 1e3:7.3f} ms = {best / rows * 1e9:5.1f} ns a row, "
              f"{best / n_touch * 1e9:5.1f} ns a touching row; median {med * 1e3:7.3f} ms")
    x, radius, pi, pj, ww, wp, wkind, wpar, t = (args[0], args[3], args[6], args[7], args[8], args[9],
                                                 args[10], args[11], args[13])
    pair_tests, wall_tests = _compiled_tests()
    for name, f, fargs, n in (("pair test", pair_tests, (x, radius, pi, pj), pi.shape[0]),
                              ("wall test", wall_tests, (x, radius, wp, ww, wkind, wpar, t), wp.shape[0])):
        if n == 0:
            continue
        f(*fargs)
        best = min(_timed(f, fargs) for _ in range(a.reps))
        print(f"  {name}: {best * 1e6:7.1f} us over {n} rows = {best / n * 1e9:5.1f} ns a row")
    return 0


def _timed(f, fargs):
    t = time.perf_counter()
    f(*fargs)
    return time.perf_counter() - t


def _compiled_tests():
    from numba import njit

    import refdem_numba.loop as L
    from refdem_numba.kernels import dot

    @njit(cache=False)
    def pair_tests(x, radius, pi, pj):
        n = 0
        for r in range(pi.shape[0]):
            i, j = pi[r], pj[r]
            d = (x[i, 0] - x[j, 0], x[i, 1] - x[j, 1], x[i, 2] - x[j, 2])
            rs = radius[i] + radius[j]
            n += np.int64(dot(d, d) < rs * rs)
        return n

    @njit(cache=False)
    def wall_tests(x, radius, wp, ww, wkind, wpar, t):
        n = 0
        for q in range(wp.shape[0]):
            i, w = wp[q], ww[q]
            delta, _ = L.wall_contact(wkind[w], wpar[w], x[i, 0], x[i, 1], x[i, 2], radius[i], t)
            n += np.int64(delta > 0.0)
        return n

    return pair_tests, wall_tests



if __name__ == "__main__":
    raise SystemExit(main())
