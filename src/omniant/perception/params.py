"""Parameters of obstacle detection (range gating) and proximity clustering.

Sources and reasons for the defaults:
- ``range_gate_m = 1.0``: the thesis keeps LIDAR returns closer than 1 m to the sensor as obstacle
  points; farther returns are ignored (the avoidance only reacts inside its warning zone anyway).
- ``link_distance_m = 0.10``: **assumption**. Two returns closer than this belong to one obstacle.
  The URG-04LX's beams are 0.352° apart (360°/1024), i.e. 6 mm apart at 1 m, and its noise is
  ±30 mm (datasheet) there, so returns from one surface are far closer than 0.10 m to their
  neighbours, while 0.10 m is well below the robot's 0.30 m width: a gap the linker bridges is a
  gap the robot could not pass anyway.
- ``max_cluster_radius_m = 0.10``: **assumption**, a choice of this project (the thesis fits one
  circle per obstacle). Each cluster becomes a disk; a long wall as one disk would close every
  passage next to it, so groups are split until every disk has at most this radius. A chunk's disk
  sticks out of the wall by its radius, so smaller is tighter around walls and costs more clusters
  (docs/perception.md, "Wall splitting").
- ``median_beams = 1`` (off; 5 in the ``omniant`` preset): a running median over that many
  neighbouring beams' ranges before detection. The URG-04LX's range noise (±30 mm, datasheet) puts
  the nearest of the many returns from a surface close to the robot about 2σ in front of it, which
  closes gaps the robot fits through; the median of 5 Gaussian readings has about 0.54 of one
  reading's standard deviation (asymptotic efficiency 2/π) and keeps a depth edge where it is. Its
  price: an object seen by fewer than ``(w + 1) / 2`` beams vanishes (3 beams = 1.06°: 18 mm at
  1 m, 6 mm at 0.3 m). Beams with no return (``inf``) or in error (``nan``, counted as no return in
  the median) take part; the grid and the tracker use the raw scan.
- ``min_points = 1``: keep every group, even a single return: dropping a thin real obstacle is
  worse than avoiding a spurious one. On the real device, 2-3 rejects mixed-pixel returns.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from omniant.core.config import check_fields
from omniant.core.errors import ConfigError


@dataclass(frozen=True, slots=True)
class DetectionParams:
    """Range gate of the LIDAR detector: a valid return counts if ``range <= range_gate_m``.

    The range is measured from the sensor origin (the raw beam range), not from the robot centre.
    """

    range_gate_m: float = field(
        default=1.0,
        metadata={"min": 0.0, "max": 100.0, "doc": "keep returns within this range of the sensor (m)"},
    )
    median_beams: int = field(
        default=1,
        metadata={
            "min": 1,
            "max": 15,
            "doc": "odd window of the running median over the scan's ranges before detection (beams); 1: off",
        },
    )

    def __post_init__(self) -> None:
        check_fields(self)
        if self.median_beams % 2 != 1:
            raise ConfigError("detection.median_beams", f"must be odd, got {self.median_beams}")


@dataclass(frozen=True, slots=True)
class ClusteringParams:
    """Proximity clustering: single linkage at ``link_distance_m``, then splitting to bounded radius."""

    link_distance_m: float = field(
        default=0.10,
        metadata={"min": 1e-4, "max": 10.0, "doc": "points closer than this are linked into one group (m)"},
    )
    max_cluster_radius_m: float = field(
        default=0.10,
        metadata={
            "min": 1e-3,
            "max": 100.0,
            "doc": "groups are split until every cluster's radius is at most this (m); 100: no splitting",
        },
    )
    min_points: int = field(
        default=1,
        metadata={"min": 1, "max": 100000, "doc": "linked groups with fewer points are dropped as noise"},
    )

    def __post_init__(self) -> None:
        check_fields(self)
