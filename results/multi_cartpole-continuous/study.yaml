name: multi_cartpole-continuous
envs:
- name: multi_cartpole
  args:
    n_agents: 6
    actions: continuous
  steps: null
  train: {}
  label: carts-6-continuous
discovery:
  enabled: true
  steps: null
  num_envs: null
  seed: 0
  set:
    mode: rollout
partitions:
  top: 2
  fixed:
  - singletons
  methods: null
  max_block_size: null
  graph: discovered
algorithms:
- locfacmac
- facmac
kappas:
- 1
seeds:
- 0
- 1
steps: 50000
train:
  threads: 1
settings:
  default: {}
evaluation:
  episodes: 64
  seed: 12345
