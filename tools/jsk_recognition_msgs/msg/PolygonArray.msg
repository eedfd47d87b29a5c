Header header
geometry_msgs/PolygonStamped[] polygons
uint32[] labels
float32[] likelihood
