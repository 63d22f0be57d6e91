"""Test oracles: independent implementations the engine is checked against."""
