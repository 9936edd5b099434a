# A cell of the padded grid; row 0 is at the top.
int32 row
int32 col
