import sys, time, numpy as np
from sensorplan.models.switched import chapter6_example
from sensorplan.solvers import hybrid_adp as H
from sensorplan.solvers.adp_problem import from_switched_lq
from diag import inst, JS
lq = chapter6_example(); p = from_switched_lq(lq)
def ctg(learner, w, x, k0, modes):
    c = 0.0
    for k in range(k0, p.N):
        m = modes[k]-1
        u = np.asarray(learner.nets.actor(x, k, w.actor[:, m])).ravel()
        c += float(x@lq.Q[m]@x + u@lq.R[m]@u); x = lq.A[m]@x + lq.B[m]@u
    return c + float(x@lq.Pf@x)
def rollout_labels(learner, w, old_modes):
    E = 2; X, XI, labels = np.empty((2, p.N)), np.zeros((E, p.N)), np.zeros((E, p.N))
    x = p.x0.copy(); xi = 0
    for k in range(p.N):
        q = []
        for nu in range(E):
            u = np.asarray(learner.nets.actor(x, k, w.actor[:, nu])).ravel()
            xn = lq.A[nu]@x + lq.B[nu]@u
            q.append((float(x@lq.Q[nu]@x + u@lq.R[nu]@u) + ctg(learner, w, xn, k+1, old_modes), xn))
        nu = int(np.argmin([a for a,_ in q]))
        X[:, k], XI[xi, k], labels[nu, k] = x, 1, 1
        x = q[nu][1]; xi = nu
    return X, XI, labels
def run(opts, seed, cycles=10):
    learner, w = H.initialise(p, opts, seed, lq)
    roll = learner.simulate(w); t=time.time()
    for c in range(1, cycles+1):
        rolls = learner.training_rollouts(w, roll)
        learner.adapt_critic(w, rolls); learner.adapt_actors(w, rolls)
        Xc, _, labc = learner.greedy_labels(w)
        X, XI, lab = rollout_labels(learner, w, roll.modes)
        acc = learner.fit_mode_actor(w, X, XI, lab)
        roll = learner.simulate(w)
        print(f"seed {seed} c{c} gap {(roll.cost/JS-1)*100:.4f}% inst {inst(roll.modes)} oracle {inst(np.argmax(lab,0)+1)} critic {inst(np.argmax(labc,0)+1)} acc {acc:.2f} t {time.time()-t:.0f}", flush=True)
name = sys.argv[1]; seeds = [int(s) for s in sys.argv[2].split(",")]
kw = eval("dict(" + (sys.argv[3] if len(sys.argv) > 3 else "") + ")")
for s in seeds: run(H.preset(name, jit=True, **kw), s)
