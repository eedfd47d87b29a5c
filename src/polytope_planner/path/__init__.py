"""B-spline path: corridor, layout and QP of the control points, solvers, certificate."""
