# A slower team for watching in RViz (add a MarkerArray display on /termes/world/markers,
# fixed frame "map"): robots take visible time per action.
planner:
  ros__parameters:
    structure: castle
    robots: 3
    rules: paper

/**/agent:
  ros__parameters:
    move_seconds: 0.2
    pickup_seconds: 0.5
    drop_seconds: 0.5
