"""Time each top-level statement of NumpyEngine.compute_forces (cProfile cannot see NumPy's
own functions): the median over the steps of a settled bench bed, statements above 0.03 ms.

    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1 \
        python docs/speed/time_force_lines.py [particles=10000]

The method's source is re-compiled with a ``time.perf_counter()`` mark before each
statement; the numbers it computes are unchanged (docs/speed/numpy_reference.md).
"""
import ast, sys, time, collections, statistics, textwrap, inspect
from refdem.reference import engine as E
src = textwrap.dedent(inspect.getsource(E.NumpyEngine.compute_forces))
tree = ast.parse(src)
fn = tree.body[0]
new_body = []
for st in fn.body:
    if isinstance(st, ast.Expr) and isinstance(getattr(st, "value", None), ast.Constant):
        continue
    mark = ast.parse(f"_T.append(({st.lineno}, _pc()))").body[0]
    new_body += [mark, st]
new_body.append(ast.parse("_T.append((-1, _pc()))").body[0])
# also mark before return inside "if Mp + Mw == 0"
fn.body = new_body
ast.fix_missing_locations(tree)
g = dict(E.__dict__); _T = []; g["_T"] = _T; g["_pc"] = time.perf_counter
exec(compile(tree, "cf", "exec"), g)
E.NumpyEngine.compute_forces = g["compute_forces"]
lines = src.split("\n")
from refdem.app.bench import settled_bed_simulation
from refdem.backend import get_backend
n = int(sys.argv[1]) if len(sys.argv) > 1 else 10000
be = get_backend("numpy")
sim = settled_bed_simulation(be, n, steps=60, settle_steps=100)
_T.clear()
res = be.run(sim, seed=0)
acc = collections.defaultdict(list)
for (a, ta), (b, tb) in zip(_T, _T[1:]):
    if a != -1:
        acc[a].append(tb - ta)
tot = 0
for ln in sorted(acc):
    med = statistics.median(acc[ln]) * 1e3; tot += med
    if med > 0.03:
        print(f"{med:6.3f} ms  {lines[ln-1].strip()[:100]}")
print("total of medians", round(tot, 2))
