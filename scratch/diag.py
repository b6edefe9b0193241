import sys, time, numpy as np
from sensorplan.models.switched import chapter6_example
from sensorplan.solvers import hybrid_adp as H
from sensorplan.solvers.adp_problem import from_switched_lq
JS = 1591.9598619507226
def inst(m):
    m = np.asarray(m); return list(np.flatnonzero(m[1:] != m[:-1]) + 1)
def run(opts, seed, cycles=10, verbose=True):
    lq = chapter6_example(); p = from_switched_lq(lq)
    t = time.time()
    learner, w = H.initialise(p, opts, seed, lq)
    roll = learner.simulate(w)
    out = []
    for c in range(1, cycles+1):
        rolls = learner.training_rollouts(w, roll)
        res = learner.adapt_critic(w, rolls)
        learner.adapt_actors(w, rolls)
        X, XI, lab = learner.greedy_labels(w)
        acc = learner.fit_mode_actor(w, X, XI, lab)
        roll = learner.simulate(w)
        g = (roll.cost/JS-1)*100
        out.append((g, inst(roll.modes)))
        if verbose: print(f"seed {seed} c{c} gap {g:.4f}% inst {inst(roll.modes)} labels {inst(np.argmax(lab,0)+1)} acc {acc:.3f} res {res:.2e} t {time.time()-t:.0f}s", flush=True)
    return out
if __name__ == "__main__":
    name = sys.argv[1]; seeds = [int(s) for s in sys.argv[2].split(",")]
    kw = eval("dict(" + (sys.argv[3] if len(sys.argv) > 3 else "") + ")")
    opts = H.preset(name, jit=True, **kw)
    for s in seeds: run(opts, s)
