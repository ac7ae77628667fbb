"""lipgym: humanoid walking on a stable-inversion LIP gait."""
