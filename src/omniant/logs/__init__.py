"""Analysis of logs: recorded runs read back and judged (see docs/nodes.md and docs/architecture.md).

- ``replay``: the recorded decisions re-run through ``Controller.decide`` (``omniant replay``);
- ``compare``: a log against the simulation of its course (``omniant compare``); ``comparison`` the
  log read, the distances and the result, ``compare_plot`` its figure;
- ``recorded``: the one resolver of a recording's configuration both use.

It reads recordings through ``rosio.record`` and never imports ``graph``.
"""

from __future__ import annotations
