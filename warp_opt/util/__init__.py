"""Small helpers every layer may use: atomic file writes, the TOML schema checker."""
