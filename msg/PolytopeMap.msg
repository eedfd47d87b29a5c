# A polytope map: convex polygons of the free space and their adjacency.
std_msgs/Header header
Polytope[] polytopes
Portal[] portals
# Region that holds the robot (or the largest region).
uint32 primary_region
# Clearance o_p (metres) the polytopes keep from every obstacle.
float64 safety_offset
# Construction parameters (metres) and figures, as JSON.
string params_json
string stats_json
