"""Python package of polytope_planner, installed by catkin (catkin_python_setup) or pip."""

import os
import re
import sys

from setuptools import setup

HERE = os.path.dirname(os.path.abspath(__file__))
PACKAGES = dict(
    packages=[
        "polytope_planner",
        "polytope_planner.app",
        "polytope_planner.maps",
        "polytope_planner.path",
        "polytope_planner.path.solvers",
        "polytope_planner.ros",
        "polytope_planner.sequence",
        "polytope_planner.testing",
    ],
    package_dir={"": "src"},
    package_data={"polytope_planner.path": ["conversion_data/*.npz"]},
)
# catkin runs this file twice: catkin_python_setup() evaluates it from interrogate_setup_dot_py.py
# (devel space; runpy, so that script stays __main__), and the install step runs it with
# CATKIN_BINARY_DIR set. Anything else is pip (tools/dev.sh setup runs `pip install --no-deps -e .`
# in build/venv), even where catkin_pkg is importable, and gets the `polytope-plan` console script.
MAIN = os.path.basename(getattr(sys.modules.get("__main__"), "__file__", None) or "")
BY_CATKIN = "CATKIN_BINARY_DIR" in os.environ or MAIN.startswith("interrogate_setup_dot_py")

if BY_CATKIN:
    from catkin_pkg.python_setup import generate_distutils_setup

    kwargs = generate_distutils_setup(**PACKAGES)
else:
    with open(os.path.join(HERE, "package.xml")) as f:
        version = re.search(r"<version>\s*([^<\s]+)\s*</version>", f.read()).group(1)
    kwargs = dict(
        name="polytope_planner",
        version=version,
        entry_points={"console_scripts": ["polytope-plan=polytope_planner.app.cli:main"]},
        **PACKAGES,
    )

setup(**kwargs)
