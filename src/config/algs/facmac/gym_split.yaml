# FACMAC on the generic gym_split adapter: a transition buffer of 1,000,000 transitions (an env config
# that any method can run on sets no buffer_size: its unit is the method's buffer, episodes or
# transitions; see default.yaml).
buffer_size: 1000000
