# Parameters of a termes team build; every node reads its own section.
#   ros2 launch termes_ros team.launch.py robots:=3 params_file:=<this file>
#   python -m termes_ros.nodes.planner --ros-args --params-file config/team.yaml
planner:
  ros__parameters:
    # Structure file (.txt .csv .json .yaml .npy) or built-in name (config/structures/).
    structure: castle
    # Spanning tree: mst, rbr, rmst, bfs, random, or the rays forest; local-search flips on it
    # (0: none).
    tree: mst
    search_flips: 0
    # Robots take the shortest way over the cells no step builds on (false: the tree as it is).
    short_trips: true
    seed: 0
    # Rings of empty cells around the structure (-1: the planner's default).
    pad: -1
    # Robot count the batches are cut for, and the rules the coordinator enforces (paper, dag).
    robots: 3
    rules: paper

coordinator:
  ros__parameters:
    # Seconds a robot's lease lasts without a heartbeat, claim or report.
    lease_seconds: 3.0
    # SQLite journal for resuming after a restart ("": none).
    journal: ""
    progress_rate: 2.0
    progress_max_rate: 20.0
    max_claim_wait: 1.0
    # Accept a different plan mid-build (drops the progress made).
    reset_on_new_plan: false

world:
  ros__parameters:
    publish_rate: 20.0
    marker_rate: 5.0
    block_size: 1.0
    frame_id: map

# Every agent, whatever its namespace (/robot1/agent, /robot2/agent, ...).
/**/agent:
  ros__parameters:
    driver: simulated
    # Simulated seconds per move, pickup and drop (0: instantaneous; whole steps then go to
    # the world in one request).
    move_seconds: 0.0
    pickup_seconds: 0.0
    drop_seconds: 0.0
    claim_wait: 1.0
    service_timeout: 5.0
    state_rate: 1.0
