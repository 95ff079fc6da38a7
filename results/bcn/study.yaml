name: bcn
envs:
- name: bcn
  args: {}
  steps: null
  train: {}
  label: null
discovery:
  enabled: true
  steps: null
  num_envs: null
  seed: 0
  set:
    mode: rollout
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
kappas:
- 1
seeds:
- 0
- 1
steps: 100000
train:
  threads: 1
settings:
  default: {}
evaluation:
  episodes: 32
  seed: 12345
