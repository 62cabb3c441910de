"""Learning: least squares (MATLAB-compatible LSQR, the factorise-once direct solver and their
tiled BLAS kernels) and fitted value iteration with a linear network.
"""
