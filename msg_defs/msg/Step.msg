# One block move between the reservoir and a cell (one step of a termes-plan/1 plan).
uint8 OP_ADD=0
uint8 OP_REMOVE=1

uint32 id
# Global wave the step belongs to.
uint32 wave
# OP_ADD or OP_REMOVE.
uint8 op
# The cell whose height changes by one.
termes_msgs/Cell cell
# Entry cell .. the cell the robot acts from; empty = from the ground.
termes_msgs/Cell[] path
