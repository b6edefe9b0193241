import sys, time, numpy as np
from sensorplan.models.switched import chapter6_example
from sensorplan.solvers import hybrid_adp as H
from diag import inst, JS
kw = eval("dict(" + sys.argv[2] + ")")
seeds = [int(s) for s in sys.argv[1].split(",")]
opts = H.ADPOptions(**{**dict(jit=True, max_cycles=10, tol=0.0), **kw})
print(opts)
good = 0
for s in seeds:
    t = time.time()
    r = H.solve_switched_lq_adp(chapter6_example(), opts, s)
    gaps = [(h.cost/JS-1)*100 for h in r.history]
    i = inst(r.rollout.modes); ok = len(i)==3 and all(abs(a-b)<=2 for a,b in zip(i,(19,34,96))) and min(gaps[1:])<=1
    good += ok
    print(f"seed {s} ok {ok} gaps " + " ".join(f"{g:.3f}" for g in gaps) + f" inst {[int(a) for a in i]} first1% {next((c for c,g in enumerate(gaps) if g<=1),None)} t {time.time()-t:.0f}s", flush=True)
print("good", good, "of", len(seeds))
