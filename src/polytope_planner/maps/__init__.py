"""Polytope map: occupancy grid -> eroded free space -> convex polytopes with adjacency."""
