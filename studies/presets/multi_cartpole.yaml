# The paper's Coupled Multi-Cart-Pole: 6 carts on a line joined by springs, individual
# rewards; the paper's partition is one cart per block (singletons), with 2-2-2 and 3-3
# as alternatives (its Figure on cart-pole partitions).  The recipe (the defaults) and the
# paper's hyperparameters (`settings`), 5 seeds; the paper does not state its step budget, 500k here.
name: multi_cartpole
envs:
  - name: multi_cartpole
    args: {n_agents: 6}
# discovery: multi_cartpole's own defaults (160k steps of fresh play; BENCHMARKS.md,
# "The critic modes' floor")
partitions:
  top: 1
  fixed:
    - singletons
    - pairs: [[0, 1], [2, 3], [4, 5]]
    - halves: [[0, 1, 2], [3, 4, 5]]
algorithms: [locfacmac, lomaq, facmac, qmix]
seeds: [0, 1, 2, 3, 4]
steps: 500000
settings:  # both profiles, where they differ: the defaults and the paper's table
  default: {}
  paper: {profile: paper}
