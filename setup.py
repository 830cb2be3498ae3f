"""Build glue that pyproject.toml cannot say: the top-level models/ folder ships inside the
wheel as the package ``lasertwin.models`` (its scenes are package data)."""

from setuptools import find_packages, setup

setup(
    packages=find_packages(include=["lasertwin", "lasertwin.*"]) + ["lasertwin.models", "lasertwin.models.panda_laser"],
    package_dir={"lasertwin.models": "models"},
    package_data={"lasertwin": ["py.typed"], "lasertwin.apps.study": ["rigs/*.toml"], "lasertwin.models": ["README.md", "panda_laser/*.xml", "panda_laser/*.md"]},
)
