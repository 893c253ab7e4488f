"""Shipped data, installed as the package nscli._data.robots (pyproject.toml maps this folder; see nscli/_data)."""
