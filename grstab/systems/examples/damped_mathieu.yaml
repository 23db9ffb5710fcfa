# The damped Mathieu equation x'' + c x' + (a - 2 q cos 2t) x = 0 with a = 2.5, q = 0.5, c = 0.1,
# written as harmonic coefficient matrices (docs/systems.md): the same system as
# `--system mathieu --param a=2.5,q=0.5,c=0.1`, uncertain part included.
name: damped_mathieu
period: 3.141592653589793        # T = pi, so w = 2 pi / T = 2 and cos1 means cos(2t)
time_unit: t
A:
  const: [[0, 1], [-2.5, -0.1]]
  cos1: [[0, 0], [1.0, 0]]       # + 2 q cos 2t in the x row
channels: [a, q]                 # absolute changes a -> a + delta_a, q -> q + delta_q
B:
  const: [[0, 0], [-1, 1]]
C:
  const: [[1, 0], [0, 0]]
  cos1: [[0, 0], [2, 0]]         # z_q = 2 cos(2t) x
initial_state: [1, 0]
