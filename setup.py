"""Which packages the build installs (the metadata is in pyproject.toml).

kneeopt and its subpackages, plus the project's top-level ``data/`` and ``urdf/`` folders as
``kneeopt._data`` and ``kneeopt._urdf``: pyproject's package finder cannot add packages that live
outside the package folder, and the checkout keeps its layout.
"""

from setuptools import find_packages, setup

setup(
    packages=find_packages(include=["kneeopt", "kneeopt.*"]) + ["kneeopt._data", "kneeopt._urdf"],
    package_dir={"kneeopt._data": "data", "kneeopt._urdf": "urdf"},
)
