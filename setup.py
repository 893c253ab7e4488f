"""Build hook of setuptools (the metadata is in pyproject.toml).

The shipped data stays where it is edited, at the top of the checkout (robots/,
scenarios/, results/), and is installed as the packages nscli._data.robots,
nscli._data.scenarios and nscli._data.results: one copy, which the wheel holds under
nscli/_data/ and an editable install maps to the checkout's folders, both found through
importlib.resources (nscli/_data/__init__.py). The files each one ships are the
package-data globs of pyproject.toml.
"""

from setuptools import find_packages, setup

DATA = {"nscli._data.robots": "robots", "nscli._data.scenarios": "scenarios", "nscli._data.results": "results"}

setup(packages=find_packages(include=["nscli", "nscli.*"]) + list(DATA), package_dir=DATA)
