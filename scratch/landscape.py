import numpy as np
from sensorplan.models.switched import chapter6_example
lq = chapter6_example()
def J(modes):
    P = lq.Pf.copy()
    for k in range(lq.N-1,-1,-1):
        i = modes[k]-1; A,B,Q,R = lq.A[i],lq.B[i],lq.Q[i],lq.R[i]
        K = np.linalg.solve(R + B.T@P@B, B.T@P@A)
        P = Q + A.T@P@(A - B@K)
    return lq.x0@P@lq.x0
def seq(s1,s2,s3):
    m = np.ones(100,int); m[s1:s2]=2; m[s3:]=2; return m
Js = J(seq(19,34,96)); print(Js)
for s in [(19,34,96),(19,32,96),(19,31,96),(19,29,96),(17,34,96),(21,34,96),(19,34,100),(19,34,98),(19,36,96),(19,34,94)]:
    print(s, (J(seq(*s))/Js-1)*100)
print('all1', (J(np.ones(100,int))/Js-1)*100)
