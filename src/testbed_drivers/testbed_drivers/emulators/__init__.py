"""Serial-level emulators of the testbed hardware (run on pseudo-terminals)."""
