# FACMAC on ManyAgent Swimmer 2x2. τ = 0.001, not the thesis's 0.005: with 0.005 and 1,000
# updates per 8,000-step round the mixed critic diverges here (Q_tot to 4e4 in 100k steps);
# docs/results.md has the checks.
target_tau: 0.001
