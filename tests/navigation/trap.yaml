# A U open towards the start, the goal behind its bottom: the local minimum of every reactive
# planner (the robot is drawn into the U and shuttles inside it). Used by tests/navigation and
# tests/nodes/test_graph.py.
format: 1
name: trap
arena: {x_min: -1.5, x_max: 4.0, y_min: -2.5, y_max: 2.5}
start: {x: 0.0, y: 0.0, theta_deg: 0.0}
waypoints: [[3.0, 0.0]]
goal_tolerance_m: 0.1
static_obstacles:
  - {type: rectangle, center: [1.2, 0.0], size: [0.1, 1.6]}
  - {type: rectangle, center: [0.75, 0.75], size: [0.8, 0.1]}
  - {type: rectangle, center: [0.75, -0.75], size: [0.8, 0.1]}
