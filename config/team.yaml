# Parameters of a termes team build; every node reads its own section, and every parameter a
# node declares is here with its default (the agent's robot_id is its namespace by default).
#   ros2 launch termes_ros team.launch.py robots:=3 params_file:=<this file>
#   python -m termes_ros.nodes.planner --ros-args --params-file config/team.yaml
# Changeable at run time (`ros2 param set /coordinator lease_seconds 5.0`; a bad value is
# refused with the reason): the coordinator's lease_seconds, rates, waits and
# reset_on_new_plan, the world's rates, block_size and frame_id, an agent's state_rate. The
# rest is read-only.
planner:
  ros__parameters:
    # Structure file (.txt .csv .json .yaml .npy) or built-in name (config/structures/).
    structure: castle
    # Spanning tree: mst, rbr, rmst, bfs, random, or the rays forest; local-search flips on it
    # (0: none). "": rays for more than one robot, else mst.
    tree: ""
    search_flips: 0
    # Robots take the shortest way over the cells no step builds on (false: the tree as it is).
    short_trips: true
    seed: 0
    # Rings of empty cells around the structure (-1: the planner's default).
    pad: -1
    # Robot count the batches are cut for, and the rules the coordinator enforces (paper, dag).
    robots: 3
    rules: dag
    # Plan the structure above at start-up (false: only Build action goals make plans).
    plan_at_start: true

coordinator:
  ros__parameters:
    # Seconds a robot's lease lasts without a heartbeat, claim or report.
    lease_seconds: 3.0
    # SQLite journal for resuming after a restart ("": none).
    journal: ""
    progress_rate: 2.0
    progress_max_rate: 20.0
    max_claim_wait: 1.0
    # Longest time a done report waits for the world to show the step done, seconds.
    confirm_wait: 2.0
    # Accept a different plan mid-build (drops the progress made).
    reset_on_new_plan: false
    # File holding the admin token for reset ("": the TERMES_ADMIN_TOKEN environment variable).
    admin_token_file: ""
    diagnostics_rate: 1.0
    # Dag rules: longest wait for the planned team before the first schedule revision, seconds.
    gather_seconds: 5.0
    # Exit (code 3, to be started again) when the world node is seen this long and none of its
    # diagnostics heard, seconds (0: never).
    deaf_seconds: 10.0

world:
  ros__parameters:
    publish_rate: 20.0
    marker_rate: 5.0
    block_size: 1.0
    frame_id: map
    # SQLite file the world keeps its state in ("": none).
    journal: ""
    diagnostics_rate: 1.0

# Every agent, whatever its namespace (/robot1/agent, /robot2/agent, ...).
/**/agent:
  ros__parameters:
    driver: simulated
    # Simulated seconds per move, pickup and drop (0: instantaneous; whole steps then go to
    # the world in one request).
    move_seconds: 0.0
    pickup_seconds: 0.0
    drop_seconds: 0.0
    # This robot's speed (the times above are divided by it) and its random pauses before
    # actions: probability per action, length in seconds, and the seed they are drawn with.
    speed_factor: 1.0
    pause_probability: 0.0
    pause_seconds: 0.0
    pace_seed: 0
    claim_wait: 1.0
    service_timeout: 5.0
    state_rate: 1.0
