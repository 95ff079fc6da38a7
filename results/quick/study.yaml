name: quick
envs:
- name: hallway
  args:
    groups:
    - - 0
      - 1
    - - 2
      - 3
    chain_length: 2
    episode_limit: 30
  steps: null
  train: {}
  label: hallway-2x2
discovery:
  enabled: true
  steps: 8000
  num_envs: 4
  seed: 0
  set: {}
partitions:
  top: 2
  fixed:
  - groups
  methods: null
  max_block_size: null
  graph: discovered
algorithms:
- locfacmac
- facmac
- qmix
kappas:
- 1
seeds:
- 0
- 1
steps: 20000
train:
  threads: 1
  profile: tuned
  num_envs: 4
  batch_size: 32
  epsilon_anneal_steps: 5000
  log_interval: 1000
  test_episodes: 32
  checkpoint_interval: 5000
settings:
  default: {}
evaluation:
  episodes: 200
  seed: 12345
