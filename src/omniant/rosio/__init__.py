"""ROS I/O: the edge where omniant's types meet ROS 2 (see docs/nodes.md and docs/architecture.md).

- ``messages``: omniant's types as ROS 2 messages and CDR bytes (rosbags' type store is the
  reference serialiser), and back;
- ``transport`` (the interface, in-process), ``zenoh_transport`` (rmw_zenoh's keys, attachments and
  liveliness tokens; ``ros_graph`` reads the tokens), ``dds_transport`` (rmw_cyclonedds' names and
  QoS); ``transport_factory.open_transport`` builds one by name;
- ``record`` (MCAP writing and reading; ``mcap_scan`` reads a damaged file), ``interrupts`` (signals
  held while a file is put in place, Ctrl-C as an exception);
- ``foxglove``: the Foxglove WebSocket server.

It imports only the library (``core`` ... ``runtime``), never ``graph`` or ``logs``.
"""

from __future__ import annotations
