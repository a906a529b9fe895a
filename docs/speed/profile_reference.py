"""cProfile of the NumPy reference on the settled bench bed (refdem/app/bench.py).

    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1 \
        python docs/speed/profile_reference.py [particles=10000] [steps=100] [out.prof]

Settles the bed for 100 untimed steps, then profiles ``steps`` steps and prints the top 28
functions by cumulative and by own time (docs/speed/numpy_reference.md).
"""
import cProfile, pstats, sys, time, io
from refdem.app.bench import settled_bed_simulation
from refdem.backend import get_backend
n = int(sys.argv[1]) if len(sys.argv) > 1 else 10000
steps = int(sys.argv[2]) if len(sys.argv) > 2 else 100
out = sys.argv[3] if len(sys.argv) > 3 else None
be = get_backend("numpy")
sim = settled_bed_simulation(be, n, steps=steps, settle_steps=100)
pr = cProfile.Profile()
t0 = time.perf_counter()
pr.enable()
res = be.run(sim, seed=0)
pr.disable()
wall = time.perf_counter() - t0
print(f"{n} particles, {res.steps} steps, {wall:.2f} s under cProfile, {n*res.steps/wall/1e6:.3f} M p-steps/s, builds {res.info['neighbour_builds']}")
for key in ("cumulative", "tottime"):
    s = io.StringIO()
    pstats.Stats(pr, stream=s).strip_dirs().sort_stats(key).print_stats(28)
    print(s.getvalue())
if out:
    pr.dump_stats(out)
