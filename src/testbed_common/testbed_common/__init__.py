"""What every testbed package shares (no package of the suite is imported from here).

:mod:`.parameters`: one schema per node (name, type, unit, shape, rule, default or required,
settable at run time or read-only, description) from which the ROS parameter descriptors, the
checks of parameter files and of run-time changes, and the documentation tables all come.
"""
