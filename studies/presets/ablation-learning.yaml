# The learner options measured one at a time (BENCHMARKS.md, "Learning"): the tuned
# profile (the defaults, "default"), the paper's table ("paper"), and the tuned profile
# with one of its choices undone each, or the option it leaves off (optimistic TD
# weighting).  Loc-FACMAC and LOMAQ over the reward groups on
# the 2 x 2 hallway (50k steps, the learning goal's budget) and the paper's 12-agent
# hallway (2M steps); 5 seeds.  No discovery: the partition is fixed.
name: ablation-learning
envs:
  - name: hallway
    label: hallway-2x2
    args: {groups: [[0, 1], [2, 3]], chain_length: 2, episode_limit: 30}
    steps: 50000
    train: {log_interval: 2500}
  - name: hallway
discovery:
  enabled: false
partitions:
  top: 0
  fixed: [groups]
algorithms: [locfacmac, lomaq]
seeds: [0, 1, 2, 3, 4]
steps: 2000000
settings:
  default: {}
  paper: {profile: paper}
  no-time: {time_input: none}
  gru: {agent_net: gru}
  unshared: {share_params: false, agent_id: false}
  whole-episodes: {chunk_len: 0, batch_size: 64, updates_per_iteration: 1}
  monotonic: {monotonic_mixer: true}
  optimistic: {optimistic_weight: 0.5}
  exploration-per-agent: {exploration: agent}
  facmac-logit-penalty: {actor_logit_reg: 0.001}
