# MaMuJoCo Ant 2x4 (SPEC §2.3): two agents, two legs each; episodes end when the torso
# leaves the healthy range (terminated) or at the time limit (truncated). The adapter's keys and
# the 8-env schedule are in profiles/mamujoco.yaml, whose values are this env's.
extends: mamujoco
