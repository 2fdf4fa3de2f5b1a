# JAD3 on ManyAgent Swimmer 2x2 (SPEC §6, thesis §7.3): individual actor update with
# independent (per-agent) critics, the setting with which all of the thesis's runs reached 200.
critic_groups: individual
