"""Running trials of a policy on scenes and reporting success rates."""
