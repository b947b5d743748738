"""The unscented Kalman filter of the package, generic over the model; three backends.

- ``sigma_points``: Merwe scaled weights and points.
- ``health``: symmetrise, Cholesky with a flag, eigenvalue-floor repair, angle wrap.
- ``core``: the numba predict + masked update template (``ukf_core_ws``).
- ``unscented``: its sigma points, residuals and h moments; ``gate``: the innovation gate.
- ``layout``: the memory layout of the compiled step (``consts``, ``mem``, ``out``).
- ``step``: the estimator's numeric step template, ``ukf_step``, ``reinitialise``.
- ``kernel``: one compiled kernel per model (``make_kernel``), ``StepBuffers``.
- ``adaptation``: excitation-aware stiffness noise, adaptive R, load filter.
- ``numpy_ukf`` / ``numba_ukf`` / ``filterpy_backend``: the backends "numpy" (readable
  vectorised reference), "numba" (default) and "filterpy".
- ``backend``: the shared problem constants and step result; ``backends``: construction.
"""
