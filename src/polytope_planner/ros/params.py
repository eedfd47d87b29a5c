"""Reading a node's private parameters once, into the core's option objects."""

import dataclasses

import rospy

from ..errors import InvalidParameterError, PolytopePlannerError
from ..planner import PlannerConfig

__all__ = ["read_params", "planner_config_from_params", "config_defaults", "run_node"]


def read_params(defaults):
    """Dict of the private parameters named in ``defaults`` (``~name``), with those defaults.

    Warns once about private parameters that no one reads (a typo in a yaml is then visible).
    """
    out = {}
    for name, default in defaults.items():
        out[name] = rospy.get_param("~" + name, default)
    try:
        ns = rospy.get_name() + "/"
        given = {p[len(ns) :] for p in rospy.get_param_names() if p.startswith(ns)}
    except Exception:  # noqa: BLE001 - a master without getParamNames: nothing to warn about
        given = set()
    unknown = sorted(k for k in given if "/" not in k and k not in defaults)
    if unknown:
        rospy.logwarn("%s: ignoring unknown parameters %s", rospy.get_name(), unknown)
    return out


def config_defaults():
    """Flat ``{parameter: default}`` of every core option (the node's own ones are added)."""
    cfg = PlannerConfig()
    out = {}
    for opts in (cfg.map, cfg.sequence, cfg.path):
        for f in dataclasses.fields(opts):
            value = getattr(opts, f.name)
            if value is None or isinstance(value, (bool, int, float, str)):
                out[f.name] = value  # None: "automatic" (e.g. one cell), settable in metres
    return out


def planner_config_from_params(params):
    """PlannerConfig of a flat parameter dict; raises InvalidParameterError with the key."""
    try:
        return PlannerConfig.from_dict({k: v for k, v in params.items() if v is not None})
    except (TypeError, ValueError) as exc:
        raise InvalidParameterError("invalid planner parameter: %s" % exc) from exc


def run_node(name, node_class, argv=None):
    """init_node, build the node object (parameters read once), spin; 1 on a bad configuration."""
    rospy.init_node(name, argv=argv)
    try:
        node_class()
    except PolytopePlannerError as exc:
        rospy.logfatal("%s: %s", name, exc)
        return 1
    rospy.spin()
    return 0
