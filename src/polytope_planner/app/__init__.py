"""Applications on top of the core: the command line and its figures."""
