"""The work buffer of the UKF step, declared once (``ukf.layout.work_views``).

The step builds its views of the buffers once (a batch loop once per run), so every
view is laid out for all measurement rows (a step with m rows uses their leading
entries) and must own its memory: no two views may share an entry, or one part of
the update would overwrite another.
"""

from __future__ import annotations

import numpy as np
import pytest

from vehicle_state_estimator.ukf.layout import work_size, work_views


@pytest.mark.parametrize(("n", "mfull"), [(4, 3), (5, 4), (11, 6), (12, 7)])
def test_work_views_do_not_overlap_and_fill_the_buffer(n, mfull):
    """Every entry of the work buffer belongs to exactly one of the 19 views."""
    work = np.zeros(work_size(n, mfull))
    views = work_views(work, n, mfull)
    assert len(views) == 19
    for k, view in enumerate(views):
        view += 2.0**k  # a distinct bit per view: an overlap would add two bits
    bits = work.astype(np.int64)
    assert np.all(bits > 0)  # no entry outside every view
    assert np.all(bits & (bits - 1) == 0)  # one bit each: no two views share an entry


@pytest.mark.parametrize(("n", "mfull"), [(4, 3), (12, 7)])
def test_work_views_have_the_sizes_of_all_rows(n, mfull):
    ns = 2 * n + 1
    shapes = [v.shape for v in work_views(np.zeros(work_size(n, mfull)), n, mfull)]
    assert shapes == [
        (n, n), (n, n), (n, n), (n, n), (ns, n), (ns, n), (n,), (n,), (mfull,), (ns, mfull),
        (mfull,), (mfull, mfull), (mfull, mfull), (n, mfull), (n, mfull), (n, mfull),
        (mfull,), (mfull,), (mfull,),
    ]  # fmt: skip
