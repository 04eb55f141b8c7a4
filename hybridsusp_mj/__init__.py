"""hybridsusp-mj."""
