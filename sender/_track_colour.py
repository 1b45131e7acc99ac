"""Self-learnt colour models for the tracker: Gaussians in YCrCb and a lip/skin classifier.

Nothing here is a fixed colour threshold: every model is fitted to pixels of the face
that is being tracked (its cheeks, its lips), and can follow slow lighting changes by
blending in new statistics. This file knows pixel statistics; it knows nothing about
where on the face the pixels came from.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import cast

import cv2
import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]

# Smallest variance per channel (levels squared), so a flat patch (a synthetic face, a
# saturated camera) still gives a usable, invertible model.
_MIN_VAR = 4.0


@dataclass(frozen=True, slots=True)
class Gaussian:
    """A Gaussian colour model over d-channel pixels: ``mean`` (d,), ``cov`` (d, d)."""

    mean: FloatArray
    cov: FloatArray

    @staticmethod
    def fit(samples: npt.NDArray[np.floating]) -> Gaussian | None:
        """Fit to (..., d) samples; with 40 or more, the 20% farthest samples are dropped
        and the fit repeated. None for fewer than 12 samples."""
        array = np.asarray(samples, dtype=np.float64)
        x = array.reshape(-1, array.shape[-1])
        if len(x) < 12:
            return None
        mean, cov = _moments(x)
        if len(x) >= 40:
            d2 = _mahalanobis2_fast(x, mean, cov)
            keep = d2 <= _quantile(d2, 0.8)
            mean, cov = _moments(x[keep])
        return Gaussian(mean, cov)

    def project(self, w: FloatArray) -> tuple[float, float]:
        """Mean and standard deviation of ``pixel @ w`` under this model."""
        return float(self.mean @ w), float(np.sqrt(max(float(w @ self.cov @ w), 1e-9)))

    def blend(self, other: Gaussian | None, rate: float) -> Gaussian:
        """Move this model a fraction ``rate`` of the way toward ``other``."""
        if other is None or rate <= 0.0:
            return self
        return Gaussian(
            (1 - rate) * self.mean + rate * other.mean, (1 - rate) * self.cov + rate * other.cov
        )

    def chroma_distance2(self, pixels: npt.NDArray[np.floating]) -> npt.NDArray[np.float64]:
        """Squared Mahalanobis distance over channels 1 and 2 only (Cr, Cb of YCrCb: the
        brightness-independent part)."""
        x = np.asarray(pixels, dtype=np.float64).reshape(-1, self.mean.shape[0])[:, 1:3]
        return _mahalanobis2(x, self.mean[1:], self.cov[1:, 1:])


def _moments(x: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Mean and covariance (plus ``_MIN_VAR``) of (n, d) samples: the numbers of
    ``x.mean(axis=0)`` and ``np.cov(x.T)`` (the same sums in the same order, without their
    slow strided reductions)."""
    mean = _column_means(x)
    d = x.shape[1]
    if len(x) > 1:
        centred = x - mean  # np.cov's X: (d, n) over these (n, d) rows
        cov = np.dot(centred.T, centred)
        cov *= np.true_divide(1, len(x) - 1)
    else:
        cov = np.zeros((d, d))
    return mean, cov + _MIN_VAR * np.eye(d)


def _column_means(x: FloatArray) -> FloatArray:
    """``x.mean(axis=0)`` of (n, d) samples, bit for bit: numpy sums a C-ordered array's
    rows one after another, and so does a running sum along each column (contiguous, so
    much faster than the strided reduction)."""
    if not x.flags.c_contiguous or len(x) == 0:
        return np.asarray(x.mean(axis=0))
    sums = np.cumsum(x.T.copy(), axis=1)[:, -1]
    return np.asarray(sums / len(x))


def _mahalanobis2(x: FloatArray, mean: FloatArray, cov: FloatArray) -> FloatArray:
    inverse = np.linalg.inv(cov)
    d = x - mean
    return np.asarray(np.einsum("ij,jk,ik->i", d, inverse, d))


def _mahalanobis2_fast(x: FloatArray, mean: FloatArray, cov: FloatArray) -> FloatArray:
    """``_mahalanobis2`` through a matrix product (several times faster, equal to within
    rounding): for ranking samples, where only their order counts."""
    d = x - mean
    product = d @ np.linalg.inv(cov)
    product *= d
    return np.asarray(product.sum(axis=1))


def _quantile(values: FloatArray, q: float) -> float:
    """``np.quantile(values, q)`` (its default linear method, the same arithmetic) of a
    1-D array with at least two values and no NaN, from a partition of a copy."""
    n = len(values)
    virtual = (n - 1) * q
    below = int(np.floor(virtual))
    above = min(below + 1, n - 1)
    gamma = virtual - below
    part = np.partition(values, (below, above))
    a, b = float(part[below]), float(part[above])
    step = b - a
    if gamma >= 0.5:
        return b - step * (1 - gamma)
    return a + step * gamma


@dataclass(frozen=True, slots=True)
class LinearClassifier:
    """Fisher's linear discriminant between two Gaussians: ``score = pixel @ w + bias``,
    positive on the ``positive`` class's side. The boundary sits where both classes are
    the same number of their own standard deviations away, so a tight lip cluster next to
    a broad skin cluster is split fairly."""

    w: FloatArray
    bias: float
    separation: float  # distance between the class means in pooled standard deviations

    @staticmethod
    def between(positive: Gaussian, negative: Gaussian) -> LinearClassifier:
        pooled = positive.cov + negative.cov
        w = np.linalg.solve(pooled, positive.mean - negative.mean)
        norm = float(np.linalg.norm(w))
        w = w / max(norm, 1e-12)
        mp, mn = float(positive.mean @ w), float(negative.mean @ w)
        sp = float(np.sqrt(max(float(w @ positive.cov @ w), 1e-9)))
        sn = float(np.sqrt(max(float(w @ negative.cov @ w), 1e-9)))
        threshold = (mp * sn + mn * sp) / (sp + sn)
        return LinearClassifier(
            w.astype(np.float64, copy=False), -threshold, (mp - mn) / np.sqrt(sp * sp + sn * sn)
        )

    def score(self, image_ycrcb: npt.NDArray[np.floating]) -> npt.NDArray[np.float32]:
        """Per-pixel score of an (h, w, d) feature image, (h, w) float32."""
        matrix = np.array([[*self.w, self.bias]], dtype=np.float32)
        image = np.asarray(image_ycrcb, dtype=np.float32)
        out = cv2.transform(image, matrix)
        return np.asarray(out.reshape(image.shape[:2]), dtype=np.float32)


def to_ycrcb(bgr: npt.NDArray[np.uint8]) -> npt.NDArray[np.float32]:
    """BGR uint8 -> YCrCb float32 (levels 0..255)."""
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2YCrCb).astype(np.float32)


def lip_features(bgr: npt.NDArray[np.uint8]) -> npt.NDArray[np.float32]:
    """BGR uint8 -> (h, w, 4) float32: CIE L*a*b* in OpenCV's 8-bit scaling and the
    pseudo-hue 255 R / (R + G), which separates lips from skin at full resolution where
    the chroma of compressed video is blocky."""
    lab = cv2.cvtColor(bgr, cv2.COLOR_BGR2Lab).astype(np.float32)
    _, green, red = cv2.split(bgr)
    hue = red.astype(np.float32)
    denominator = green.astype(np.float32)
    denominator += hue
    denominator += 1.0
    hue *= 255.0
    hue /= denominator
    return cast(npt.NDArray[np.float32], cv2.merge([lab, hue]))


def otsu_threshold(values: npt.NDArray[np.floating], bins: int = 64) -> float:
    """Otsu's threshold of a 1-D sample (maximum between-class variance)."""
    v = np.asarray(values, dtype=np.float64).ravel()
    lo, hi = float(v.min()), float(v.max())
    if hi - lo < 1e-9:
        return lo
    counts, edges = _histogram(v, bins, lo, hi)
    centres = (edges[:-1] + edges[1:]) / 2
    w0 = np.cumsum(counts)
    w1 = w0[-1] - w0
    s0 = np.cumsum(counts * centres)
    m0 = s0 / np.maximum(w0, 1)
    m1 = (s0[-1] - s0) / np.maximum(w1, 1)
    between = w0 * w1 * (m0 - m1) ** 2
    return float(edges[int(np.argmax(between[:-1])) + 1])


def _histogram(
    values: FloatArray, bins: int, lo: float, hi: float
) -> tuple[npt.NDArray[np.intp], FloatArray]:
    """``np.histogram(values, bins, range=(lo, hi))`` of values within [lo, hi], lo < hi:
    numpy's own arithmetic for equal bins (a bin index from the scaled value, corrected
    by one where it disagrees with the edges; the last bin holds its right edge too),
    without the general function's checks and copies."""
    edges = np.linspace(lo, hi, bins + 1)
    index = ((values - lo) / (hi - lo) * bins).astype(np.intp)
    index[index == bins] -= 1
    index[values < edges[index]] -= 1
    index[(values >= edges[index + 1]) & (index != bins - 1)] += 1
    return np.bincount(index, minlength=bins), edges
