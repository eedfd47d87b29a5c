"""The interpreter the package's nodes run under, for the rostests (a helper, not a test).

The .test files start this package's nodes with ``launch-prefix="$(optenv
POLYTOPE_PLANNER_NODE_PYTHON)"``: empty by default (each node runs under its own ``#!``
interpreter), an interpreter when tools/dev.sh runs the rostests again under another Python
(``cmd_py``: build/venv38/bin/python, for ROS Noetic's 3.8). :func:`assert_node_python` makes a
test fail when a node did not run under it, e.g. a prefix missing from a .test file; the test
scripts themselves run under the default interpreter.
"""

import os
import time
import xmlrpc.client

import rosgraph

__all__ = ["NODE_PYTHON_ENV", "assert_node_python", "node_pid"]

NODE_PYTHON_ENV = "POLYTOPE_PLANNER_NODE_PYTHON"


#: how long a node may take to register with the master (s): a node started under another
#: Python may still be importing when the test begins
REGISTER_TIMEOUT = 60.0


def node_pid(name, caller="/node_python", timeout=REGISTER_TIMEOUT):
    """The pid of a ROS node's process (the master's lookupNode, then the node's getPid),
    waiting up to ``timeout`` seconds for the node to register."""
    master = rosgraph.Master(caller)
    deadline = time.monotonic() + timeout
    while True:
        try:
            uri = master.lookupNode(name)
            return xmlrpc.client.ServerProxy(uri).getPid(caller)[2]
        except (rosgraph.MasterError, OSError):  # not registered (or not serving) yet
            if time.monotonic() > deadline:
                raise
            time.sleep(0.2)


def node_interpreter(name):
    """``(argv[0], executable)`` of a node's process, the executable with links resolved."""
    pid = node_pid(name)
    with open("/proc/%d/cmdline" % pid, "rb") as f:
        argv0 = f.read().split(b"\0")[0].decode()
    return argv0, os.path.realpath("/proc/%d/exe" % pid)


def assert_node_python(test, names):
    """Each node in ``names`` runs under ``$POLYTOPE_PLANNER_NODE_PYTHON`` (started as it, so a
    venv's python, and the same executable), or under some Python where that is unset."""
    want = os.environ.get(NODE_PYTHON_ENV, "")
    for name in names:
        argv0, exe = node_interpreter(name)
        print("%s runs %s (%s)" % (name, argv0, exe))
        if want:
            test.assertEqual(
                (argv0, exe),
                (want, os.path.realpath(want)),
                "%s does not run under %s=%s" % (name, NODE_PYTHON_ENV, want),
            )
        else:
            test.assertIn("python", os.path.basename(exe), name)
