"""What ``spinoza bench stereo`` compares: StereoBM's nearest settings to our disparity range, and both
matchers on the same number of threads."""

from __future__ import annotations

import cv2
import pytest

from spinoza import bench
from spinoza.perception import stereo


@pytest.mark.parametrize(
    ("ours", "theirs"), [(20, [16, 32]), (64, [64]), (16, [16]), (5, [16]), (33, [32, 48])]
)
def test_stereobm_runs_the_multiples_of_16_nearest_our_range(ours: int, theirs: list[int]) -> None:
    assert bench.stereobm_disparities(ours) == theirs


def test_both_matchers_share_one_thread_count_and_get_theirs_back() -> None:
    sad, cv = stereo.SAD_THREADS, cv2.getNumThreads()
    with bench.threads_for_both(1):
        assert stereo.SAD_THREADS == 1 and cv2.getNumThreads() == 1
    assert (stereo.SAD_THREADS, cv2.getNumThreads()) == (sad, cv)
    with pytest.raises(RuntimeError), bench.threads_for_both(1):
        raise RuntimeError("a failing timing")
    assert (stereo.SAD_THREADS, cv2.getNumThreads()) == (sad, cv)
