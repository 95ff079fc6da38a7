# The paper's Bounded Cooperative Navigation: 9 robots in a 3 x 3 grid of overlapping
# regions (the env's defaults), one robot per block as in the paper, plus the top
# discovered partition; the paper's hyperparameters, 5 seeds, 1M steps (the paper does
# not state its budget).
name: bcn
envs:
  - name: bcn
discovery:
  steps: 60000
partitions:
  top: 1
  fixed: [singletons]
algorithms: [locfacmac, lomaq, facmac, qmix]
seeds: [0, 1, 2, 3, 4]
steps: 1000000
