"""Golden outputs of seeded learning runs: the trees, change flags, modes and actions that must not change."""
