# One convex polygon of the free space, metres in the frame of the enclosing PolytopeMap.
# Vertices counter-clockwise, first vertex not repeated.
float64[] x
float64[] y
# Half-spaces a_x[k] * x + a_y[k] * y <= b[k], unit normals; row k is the edge from vertex k
# to vertex k + 1.
float64[] a_x
float64[] a_y
float64[] b
# Id of the connected free region the polygon belongs to.
uint32 region
