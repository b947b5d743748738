"""The unscented Kalman filter of the package, three interchangeable backends.

- ``sigma_points``: Merwe scaled weights and points.
- ``health``: symmetrise, Cholesky with a flag, eigenvalue-floor repair, angle wrap.
- ``numpy_ukf``: the readable vectorised reference (backend "numpy").
- ``numba_ukf``: the same maths as one numba kernel (backend "numba", default).
- ``filterpy_backend``: filterpy's UnscentedKalmanFilter (backend "filterpy").
- ``backend``: the shared problem constants, step result and ``make_backend``.
"""
