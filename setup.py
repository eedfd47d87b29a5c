"""Python package of polytope_planner, installed by catkin (catkin_python_setup) or pip."""

from setuptools import setup

try:  # inside a catkin build
    from catkin_pkg.python_setup import generate_distutils_setup

    kwargs = generate_distutils_setup(
        packages=["polytope_planner", "polytope_planner.ros"],
        package_dir={"": "src"},
        package_data={"polytope_planner": ["conversion_data/*.npz"]},
    )
except ImportError:  # plain pip install (no ROS): the core and the command line
    kwargs = dict(
        name="polytope_planner",
        version="0.1.0",
        packages=["polytope_planner", "polytope_planner.ros"],
        package_dir={"": "src"},
        package_data={"polytope_planner": ["conversion_data/*.npz"]},
        entry_points={"console_scripts": ["polytope-plan=polytope_planner.cli:main"]},
    )

setup(**kwargs)
