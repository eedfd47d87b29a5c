# The shared boundary segment of two neighbouring polytopes i < j.
uint32 i
uint32 j
# Index of the edge of polytope i (and of j) that contains the segment.
uint32 edge_i
uint32 edge_j
geometry_msgs/Point a
geometry_msgs/Point b
