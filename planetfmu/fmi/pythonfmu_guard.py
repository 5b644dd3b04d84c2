"""A workaround of pythonfmu 0.7 for the slaves in fmu_src/: a hook that raises must not corrupt the host.

Kept apart from the variable lists (:mod:`.variables`): this is about the
wrapper's reference counting, not the FMUs' interface.
"""

from __future__ import annotations

import functools

__all__ = ["PYTHONFMU_HOOKS", "survive_hook_errors"]

# The Python methods pythonfmu's C++ wrapper calls on a slave.  When one raises,
# the wrapper (PySlaveInstance::handle_py_exception) releases its references to
# the slave, its class and its log queue, and fmi2FreeInstance releases them a
# second time (~PySlaveInstance): one release too many.  Unguarded, a few dozen
# failed initialisations in one process free the slave class while it is in
# use, and the host crashes in the garbage collector.
PYTHONFMU_HOOKS = (
    "setup_experiment", "enter_initialization_mode", "exit_initialization_mode", "do_step", "terminate",
    "get_real", "get_integer", "get_boolean", "get_string", "set_real", "set_integer", "set_boolean", "set_string",
    "_get_fmu_state", "_set_fmu_state",
)


def survive_hook_errors(cls):
    """Class decorator for a pythonfmu slave: an exception in a hook no longer corrupts the host.

    Before an exception leaves a hook, the reference counts of the slave, its
    class and its log queue are raised by one (``Py_IncRef``, no owner), which
    the wrapper's extra release at fmi2FreeInstance takes back: the objects
    are then freed exactly when they would have been without the error.  The
    exception still reaches the host as fmi2Fatal, with the logged message.
    Only the hooks the wrapper calls after instantiation are guarded
    (:data:`PYTHONFMU_HOOKS`).
    """
    for name in PYTHONFMU_HOOKS:
        setattr(cls, name, _balanced_on_error(getattr(cls, name)))
    return cls


def _balanced_on_error(method):
    @functools.wraps(method)
    def hook(self, *args, **kwargs):
        try:
            return method(self, *args, **kwargs)
        except BaseException:
            import ctypes

            for obj in (type(self), self, self.log_queue):
                ctypes.pythonapi.Py_IncRef(ctypes.py_object(obj))
            raise

    return hook
