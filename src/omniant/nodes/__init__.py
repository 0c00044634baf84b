"""The edge where omniant meets ROS 2 (see docs/nodes.md).

- ``messages``: omniant's types as ROS 2 messages and CDR bytes (rosbags' type store is the
  reference serialiser), and back;
- ``transport`` (in-process), ``zenoh_transport`` (rmw_zenoh's keys, attachments and liveliness
  tokens; ``ros_graph`` reads the tokens), ``dds_transport`` (rmw_cyclonedds' names and QoS);
- ``graph``: the robot as nodes (LIDAR, RADAR, base, odometry, perception, planner) over any
  transport; ``launch`` runs them as processes; ``goal`` validates goals and routes from outside;
- ``record`` (MCAP), ``replay`` (decisions re-run on a recording), ``compare`` (a log against its
  simulation), ``live`` (publishing a run, ``omniant echo``), ``cli`` (the commands' options).
"""

from __future__ import annotations
