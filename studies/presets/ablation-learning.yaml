# The learner options measured one at a time (BENCHMARKS.md, "Learning" and "Learning out
# of the box"): the recipe (the defaults, "default"), the hallway's tuned profile
# ("tuned"), the paper's table ("paper"), and the recipe with one of its choices undone
# each, or one of the tuned hallway profile's choices added (exploring per group, the logit
# penalty of 0.05; its signed mixers only in "tuned", as LOMAQ's argmax needs monotonic
# ones), or the option both leave off (optimistic TD weighting).  Loc-FACMAC and LOMAQ over the reward groups on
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
  tuned: {profile: tuned}
  paper: {profile: paper}
  no-time: {time_input: none}
  gru: {agent_net: gru}
  unshared: {share_params: false, agent_id: false}
  whole-episodes: {chunk_len: 0, batch_size: 64, updates_per_kstep: 0, updates_per_iteration: 1}
  optimistic: {optimistic_weight: 0.5}
  exploration-per-block: {exploration: block}
  logit-penalty: {actor_logit_reg: 0.05}
