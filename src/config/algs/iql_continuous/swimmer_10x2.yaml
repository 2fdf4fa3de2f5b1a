# iql_continuous on swimmer_10x2: the method's settings as on the other MuJoCo envs here (algs/iql_continuous/ant.yaml),
# not its continuous-Pistonball defaults (algs/iql_continuous.yaml). The thesis's own: docs/thesis_configs.md §8.
extends: ant
