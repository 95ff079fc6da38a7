# The paper's partition ablation (its Section V-D figure): Loc-FACMAC on the 12-agent
# Hallway over 5 blocks (the reward groups), 2 blocks (agents 0-5 and 6-11) and 1 block
# (which is FACMAC), 5 seeds.  No discovery: the partitions are fixed.
name: ablation-hallway
envs:
  - name: hallway
discovery:
  enabled: false
partitions:
  top: 0
  fixed:
    - groups
    - halves: [[0, 1, 2, 3, 4, 5], [6, 7, 8, 9, 10, 11]]
    - single
algorithms: [locfacmac]
seeds: [0, 1, 2, 3, 4]
steps: 2000000
