"""An out-of-tree nscli plugin: each method and task kind is one module, found by nscli
through the entry points of this distribution (pyproject.toml)."""
