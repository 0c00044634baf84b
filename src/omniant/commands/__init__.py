"""The ``omniant`` command's subcommands that reach the robot and the node graph (``robot``,
``launch``, ``echo``, ``send-waypoint``, ``graph``): thin argument handling over ``runtime``,
``emulation`` and ``nodes``. They sit with ``omniant.cli`` at the top of the import graph, so no
library package imports them.
"""
