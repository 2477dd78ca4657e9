"""Package discovery for the src-less layout: every package under the five top-level folders becomes ``swingopt.<folder>...``.

Everything else (metadata, dependencies, entry points) is in pyproject.toml.
"""

from setuptools import find_packages, setup

ROOTS = ("pipeline", "robots", "stages", "reports", "conf")
DATA = ("*.yaml", "*.urdf", "*.md", "LICENSE", "*.j2")

packages = [f"swingopt.{root}" for root in ROOTS] + [f"swingopt.{root}.{sub}" for root in ROOTS for sub in find_packages(root)]
setup(
    packages=packages,
    package_dir={f"swingopt.{root}": root for root in ROOTS},
    package_data={pkg: list(DATA) for pkg in packages},
)
