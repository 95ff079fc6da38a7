# The README's main job: a small hallway (2 reward groups of 2 agents, corridors of 2
# cells) from discovery to report.  Loc-FACMAC over the top 2 discovered partitions (and
# the env's groups, if discovery did not find them) against FACMAC and QMIX, 2 seeds;
# about 9 minutes on 2 cores (BENCHMARKS.md, "Studies: the quick preset").
name: quick
envs:
  - name: hallway
    label: hallway-2x2
    args: {groups: [[0, 1], [2, 3]], chain_length: 2, episode_limit: 30}
discovery:
  steps: 8000
  num_envs: 4
partitions:
  top: 2
  fixed: [groups]  # labelled top0=groups when discovery finds them
algorithms: [locfacmac, facmac, qmix]
seeds: [0, 1]
steps: 20000
# The hallway's tuned profile, not the recipe: on this hallway the recipe's best.pt stayed
# at 0.82 of 2 ("everyone walks") on 5 of 5 seeds within 50k steps (BENCHMARKS.md,
# "Learning out of the box")
train: {profile: tuned, threads: 1, num_envs: 4, batch_size: 32, epsilon_anneal_steps: 5000, log_interval: 1000,
        test_episodes: 32, checkpoint_interval: 5000}
evaluation: {episodes: 200}
