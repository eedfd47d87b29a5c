# rosdep keys this package needs that rosdistro does not define (checked against ros/rosdistro
# rosdep/base.yaml and python.yaml: no key for pyomo, cyipopt, a pip shapely or a C compiler;
# python3-mapbox-earcut-pip, python3-dev, pkg-config, cython3, python3-wheel, python3-pip and
# coinor-libipopt-dev come from rosdistro itself).
# Use:  echo "yaml file://$PWD/rosdep/polytope_planner.yaml" \
#         | sudo tee /etc/ros/rosdep/sources.list.d/50-polytope-planner.list && rosdep update
#
# The pip keys name packages without versions: rosdep verifies a pip key by looking its package
# string up in `pip freeze`, so `cyipopt==1.2.0` would install and then fail as "Failed to detect
# successful installation" (ros-infrastructure/rosdep#873, #900, #971). rosdep also installs pip
# keys with `pip install -U NAME`, which on Python 3.8 picks cyipopt 1.7.0 (needs numpy >= 1.25)
# and cannot pass --no-build-isolation. So on ROS Noetic the versions are pinned in
# requirements-noetic.txt: `rosdep install --skip-keys` skips the four pip keys of package.xml
# (python3-shapely-pip, python3-pyomo-pip, python3-cyipopt-pip, python3-mapbox-earcut-pip), the
# README's pip step installs them, and `rosdep check` then finds them (by name).
python3-shapely-pip:
  # shapely >= 2.0 (focal's and bookworm's apt python3-shapely are 1.7 and 1.8; noble's is 2.0.3)
  debian:
    pip:
      packages: [shapely]
  ubuntu:
    '*':
      pip:
        packages: [shapely]
    noble: [python3-shapely]
python3-pyomo-pip:
  debian:
    pip:
      packages: [pyomo]
  ubuntu:
    pip:
      packages: [pyomo]
python3-cyipopt-pip:
  # builds from source against coinor-libipopt-dev: needs Cython, a compiler, python3-dev, pkg-config
  debian:
    pip:
      packages: [cyipopt]
  ubuntu:
    pip:
      packages: [cyipopt]
build-essential:
  # a C/C++ compiler (cyipopt's extension, the nav_core plugin); rosdistro's nearest key is g++-static
  debian: [build-essential]
  ubuntu: [build-essential]
