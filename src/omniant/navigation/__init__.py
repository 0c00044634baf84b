"""Navigation beyond the reactive limit: the local occupancy grid, the grid planner and the stuck
monitor (docs/navigation.md)."""
