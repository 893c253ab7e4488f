"""Shipped data, installed as the package nscli._data.results (pyproject.toml maps this folder; see nscli/_data)."""
