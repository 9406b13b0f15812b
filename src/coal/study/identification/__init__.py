"""Which readings of the paper reproduce Table I: an exhaustive identification on a lattice."""
