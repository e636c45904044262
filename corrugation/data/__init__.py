"""Site configurations and the embedded sample season."""
