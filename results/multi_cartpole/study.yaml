name: multi_cartpole
envs:
- name: multi_cartpole
  args:
    n_agents: 6
  steps: null
  train: {}
  label: null
discovery:
  enabled: true
  steps: 60000
  num_envs: null
  seed: 0
  set: {}
partitions:
  top: 1
  fixed:
  - singletons
  - pairs:
    - - 0
      - 1
    - - 2
      - 3
    - - 4
      - 5
  - halves:
    - - 0
      - 1
      - 2
    - - 3
      - 4
      - 5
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
