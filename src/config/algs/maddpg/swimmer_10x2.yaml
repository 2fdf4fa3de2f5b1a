# maddpg on swimmer_10x2: the method's settings as on the other MuJoCo envs here (algs/maddpg/ant.yaml),
# not its continuous-Pistonball defaults (algs/maddpg.yaml). The thesis's own: docs/thesis_configs.md §8.
extends: ant
