"""largest_blob_centroid labels only the bounding box of the mask's pixels: the same blob and
centroid as labelling the whole frame (the reference below), ties and border blobs included."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from adnode_ros.perception.blob_tracker import largest_blob_centroid


def full_frame_centroid(mask: np.ndarray, min_area_px: int) -> tuple[float, float] | None:
    n, _, stats, centroids = cv2.connectedComponentsWithStats(mask, connectivity=8)
    if n <= 1:
        return None
    areas = stats[1:, cv2.CC_STAT_AREA]
    best = int(np.argmax(areas))
    if areas[best] < min_area_px:
        return None
    return float(centroids[1 + best][0]), float(centroids[1 + best][1])


@pytest.mark.parametrize("seed", range(40))
def test_cropped_labelling_matches_the_full_frame(seed):
    rng = np.random.default_rng(seed)
    mask = np.zeros((120, 160), np.uint8)
    for _ in range(rng.integers(0, 5)):  # rectangles and discs, some touching the border
        x, y = rng.integers(0, 160), rng.integers(0, 120)
        if rng.random() < 0.5:
            w, h = rng.integers(0, 12, 2)
            cv2.rectangle(mask, (int(x), int(y)), (int(x + w), int(y + h)), 255, -1)
        else:
            cv2.circle(mask, (int(x), int(y)), int(rng.integers(1, 8)), 255, -1)
    mask[rng.random(mask.shape) < 0.002] = 255  # speckle
    expected = full_frame_centroid(mask, 6)
    got = largest_blob_centroid(mask, 6)
    if expected is None:
        assert got is None
    else:
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-9)


def test_an_empty_mask_has_no_blob():
    assert largest_blob_centroid(np.zeros((10, 10), np.uint8), 1) is None
