# Figures of a plan (termes-plan/1 "stats") and of its offline schedule.
# Number of steps (block moves between the reservoir and a cell).
uint32 steps
# Highest wave number.
uint32 waves
# Tree score of the marker dynamic program (equals steps).
uint32 score
# 2 x steps: every step is one pickup and one drop-off.
uint32 pickups_dropoffs
# Blocks in the finished structure: the lower bound on steps.
uint32 blocks
# Batches of the offline schedule for the plan's robot count (paper rules).
uint32 batches
