"""The graph: the robot as ROS 2 nodes (see docs/nodes.md and docs/architecture.md).

- ``nodes``: LIDAR, RADAR, base, odometry, perception and planner nodes over any transport;
- ``launch``: runs them as processes (``omniant launch``);
- ``goal``: goals and routes from outside (``/goal_pose``, ``/plan``), validated;
- ``live``: publishing a run as it happens and ``omniant echo``;
- ``foxglove_feeds``, ``foxglove_course``: what the Foxglove server of ``rosio`` is fed (the run's
  topics, ``/tf``, the course as a MarkerArray).

It builds on ``rosio`` (messages, transports, MCAP) and never imports ``logs``.
"""

from __future__ import annotations
