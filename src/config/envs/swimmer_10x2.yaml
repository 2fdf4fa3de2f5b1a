# ManyAgent Swimmer 10x2 (SPEC §2.2): 10 agents x 2 hinges, otherwise envs/swimmer.yaml.
extends: swimmer
env_args:
  agent_conf: 10x2
