# The paper's Hallway: 12 agents in 5 reward groups {0,1} {2,3} {4,5} {6,7,8} {9,10,11}
# (the env's defaults), the recipe (the defaults) and the paper's hyperparameters (`settings`), 5 seeds.
# Loc-FACMAC and LOMAQ over the top 2 discovered partitions and the env's groups,
# against FACMAC and QMIX.  The paper does not state its step budget; 2M steps here.
name: hallway
envs:
  - name: hallway
discovery: {}  # the hallway's discovery defaults (depgraph.discovery.ENV_DEFAULTS): 400k steps of uniform play
partitions:
  top: 2
  fixed: [groups]
algorithms: [locfacmac, lomaq, facmac, qmix]
seeds: [0, 1, 2, 3, 4]
steps: 2000000
settings:  # both profiles, where they differ: the defaults and the paper's table
  default: {}
  paper: {profile: paper}
