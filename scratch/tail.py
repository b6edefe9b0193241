import numpy as np
from sensorplan.models.switched import chapter6_example
from sensorplan.solvers import hybrid_adp as H
from sensorplan.solvers.switched_lqr import solve_exact
from sensorplan.solvers.adp_problem import from_switched_lq
lq = chapter6_example(); ex = solve_exact(lq)
opts = H.ADPOptions(jit=True, max_cycles=10, tol=0.0, critic_target='backward', optimiser='adam', mode_labels='rollout')
r = H.solve_switched_lq_adp(lq, opts, 1)
w = r.weights
learner, _ = H.initialise(from_switched_lq(lq), opts, 1, lq)
# exact per-mode feedback for the optimal sequence: Riccati backward
P = lq.Pf.copy(); Ks = {}
for k in range(99, -1, -1):
    Kk = []
    for i in range(2):
        A,B,Q,R = lq.A[i],lq.B[i],lq.Q[i],lq.R[i]
        Kk.append(np.linalg.solve(R + B.T@P@B, B.T@P@A))
    Ks[k] = Kk
    i = ex.modes[k]-1; A,B,Q,R = lq.A[i],lq.B[i],lq.Q[i],lq.R[i]
    P = Q + A.T@P@(A - B@Kk[i])
for k in list(range(0,100,10)) + list(range(90,100)):
    x = ex.x[k]
    u = [np.asarray(learner.nets.actor(x, k, w.actor[:, i])).item() for i in range(2)]
    us = [(-Ks[k][i]@x).item() for i in range(2)]
    print(k, ex.modes[k], "x", np.round(x,4), "actor", np.round(u,4), "opt", np.round(us,4), "rel err", np.round([(a-b)/abs(b) for a,b in zip(u,us)],3))
