# The paper's Bounded Cooperative Navigation: 9 robots in a 3 x 3 grid of overlapping
# regions (the env's defaults), one robot per block as in the paper, plus the top
# discovered partition; the recipe (the defaults) and the paper's hyperparameters (`settings`),
# 5 seeds, 1M steps (the paper does not state its budget).  Discovery runs on the simulator (`--mode rollout`): the pair
# critics' bcn graph is noise (ROC AUC 0.37-0.83 over seeds 0-4), the rollouts' is the
# region graph (1.0 on 5 of 5, about 5 s; BENCHMARKS.md).
name: bcn
envs:
  - name: bcn
discovery:
  set: {mode: rollout}
partitions:
  top: 1
  fixed: [singletons]
algorithms: [locfacmac, lomaq, facmac, qmix]
seeds: [0, 1, 2, 3, 4]
steps: 1000000
settings:  # both profiles, where they differ: the defaults and the paper's table
  default: {}
  paper: {profile: paper}
