"""Build hook: ship problems/ (the example vehicle and problem files) as ``odin_ocp.examples``.

Everything else is configured in pyproject.toml.
"""

from setuptools import find_packages, setup

setup(
    packages=find_packages("src") + ["odin_ocp.examples"],
    package_dir={"": "src", "odin_ocp.examples": "problems"},
    package_data={"odin_ocp": ["data/*.yaml", "data/t200/*.csv", "data/t200/README.md"],
                  "odin_ocp.examples": ["*.yaml", "*.md"]},
    # The 2016 BlueROV files embed the thesis's measured thrust table, whose data come with
    # no licence, and the Tartan AUV files the team's parameters from a repository without one:
    # they stay in the repository and are not shipped in the package.
    exclude_package_data={"odin_ocp.examples": ["bluerov_2016*", "tauv_2022*"]},
)
