"""A background worker that always works on the newest item (maps arrive faster than they
are built)."""

import threading

import rospy

__all__ = ["LatestWorker"]


class LatestWorker:
    """Runs ``fn(item)`` in a daemon thread for the newest submitted item.

    :meth:`submit` never blocks. While ``fn`` runs, newer items replace the waiting one (latest
    wins): at most one item waits, and it is the newest. An exception in ``fn`` is logged and
    the worker goes on; the thread ends with rospy's shutdown.
    """

    def __init__(self, fn, name="worker"):
        self._fn = fn
        self._cv = threading.Condition()
        self._item = None
        self._has_item = False
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def submit(self, item):
        """Queue ``item``, replacing any item still waiting."""
        with self._cv:
            self._item, self._has_item = item, True
            self._cv.notify()

    def _run(self):
        while not rospy.is_shutdown():
            with self._cv:
                while not self._has_item:
                    self._cv.wait(0.5)
                    if rospy.is_shutdown():
                        return
                item, self._item, self._has_item = self._item, None, False
            try:
                self._fn(item)
            except Exception:  # noqa: BLE001 - the worker must survive anything
                rospy.logerr("%s: unexpected error", rospy.get_name(), exc_info=True)
