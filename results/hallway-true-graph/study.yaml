name: hallway
envs:
- name: hallway
  args: {}
  steps: null
  train: {}
  label: null
discovery:
  enabled: true
  steps: 100000
  num_envs: 8
  seed: 0
  set: {}
partitions:
  top: 1
  fixed:
  - groups
  methods: null
  max_block_size: null
  graph: 'true'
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
- 2
steps: 300000
train:
  threads: 1
evaluation:
  episodes: 32
  seed: 12345
