"""Shipped data, installed as the package nscli._data.scenarios (pyproject.toml maps this folder; see nscli/_data)."""
