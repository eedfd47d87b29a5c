"""Python package of polytope_planner, installed by catkin (catkin_python_setup) or pip."""

from setuptools import setup

PACKAGES = [
    "polytope_planner",
    "polytope_planner.app",
    "polytope_planner.maps",
    "polytope_planner.path",
    "polytope_planner.path.solvers",
    "polytope_planner.ros",
    "polytope_planner.sequence",
    "polytope_planner.testing",
]

try:  # inside a catkin build
    from catkin_pkg.python_setup import generate_distutils_setup

    kwargs = generate_distutils_setup(
        packages=PACKAGES,
        package_dir={"": "src"},
        package_data={"polytope_planner.path": ["conversion_data/*.npz"]},
    )
except ImportError:  # plain pip install (no ROS): the core and the command line
    kwargs = dict(
        name="polytope_planner",
        version="0.1.0",
        packages=PACKAGES,
        package_dir={"": "src"},
        package_data={"polytope_planner.path": ["conversion_data/*.npz"]},
        entry_points={"console_scripts": ["polytope-plan=polytope_planner.app.cli:main"]},
    )

setup(**kwargs)
