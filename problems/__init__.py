"""Problem schema, loader and the shipped TOML scenarios."""
