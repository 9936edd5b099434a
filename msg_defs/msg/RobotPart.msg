# One robot's share of a schedule revision: its steps in order, and the waits of its actions
# (an action is one move or block operation of its steps, counted from 0 over all of them).
uint32[] step_ids
# Parallel arrays: action wait_action[i] may start once the robot in slot wait_slot[i] has
# completed more than wait_index[i] actions of this revision.
uint32[] wait_action
uint32[] wait_slot
uint32[] wait_index
