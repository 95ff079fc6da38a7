name: mpe2-simple-spread
envs:
- name: pettingzoo/mpe2.simple_spread_v4
  args:
    N: 3
    local_ratio: 0.5
    max_cycles: 25
  steps: null
  train: {}
  label: simple-spread-3
discovery:
  enabled: true
  steps: 40000
  num_envs: null
  seed: 0
  set: {}
partitions:
  top: 1
  fixed:
  - singletons
  methods: null
  max_block_size: null
  graph: discovered
algorithms:
- locfacmac
- lomaq
- facmac
- qmix
- locppo
- mappo
- ippo
kappas:
- 1
seeds:
- 0
- 1
steps: 100000
train:
  threads: 1
  num_envs: 8
settings:
  default: {}
evaluation:
  episodes: 64
  seed: 12345
