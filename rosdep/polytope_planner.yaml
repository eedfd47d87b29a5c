# rosdep keys this package needs that rosdistro does not define (checked against
# ros/rosdistro rosdep/python.yaml: it has no key for pyomo or cyipopt).
# Use:  echo "yaml file://$PWD/rosdep/polytope_planner.yaml" \
#         | sudo tee /etc/ros/rosdep/sources.list.d/50-polytope-planner.list && rosdep update
python3-pyomo-pip:
  debian:
    pip:
      packages: [pyomo]
  ubuntu:
    pip:
      packages: [pyomo]
python3-cyipopt-pip:
  debian:
    pip:
      packages: [cyipopt]
  ubuntu:
    pip:
      packages: [cyipopt]
