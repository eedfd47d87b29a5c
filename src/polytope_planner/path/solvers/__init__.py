"""QP back-ends of the B-spline problem."""
