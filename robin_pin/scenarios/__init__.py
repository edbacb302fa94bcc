"""Scenario files shipped with robin_pin (TOML)."""
