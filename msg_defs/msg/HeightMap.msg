# Block heights of a grid of cells, row-major (row 0 at the top).
std_msgs/Header header
uint32 rows
uint32 cols
# rows * cols entries; heights[r * cols + c] is the height of cell (r, c).
int32[] heights
