# One edge of the plan's spanning tree: a cell and its parent (towards the entry cell).
termes_msgs/Cell child
termes_msgs/Cell parent
