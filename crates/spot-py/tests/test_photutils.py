"""Interop with photutils: the same Gaussian spots located by
``photutils.centroids.centroid_2dg`` and by ``spot.detect(..., "gauss")`` agree,
in the same coordinate convention (centre of the first pixel at (0, 0)).

Tolerance: 0.01 px per axis on noiseless spots and 0.05 px with noise. The
models differ slightly — photutils fits a Gaussian sampled at pixel centres, spot
a pixel-integrated one — which moves an off-centre estimate by far less than
0.01 px at σ = 1.8 px (measured below); with noise both estimators scatter by
about their CRLB (≈ 0.01–0.02 px here) and independently of each other, so
0.05 px is over 3σ of their difference."""

from __future__ import annotations

import numpy as np
import pytest

import spot

photutils_centroids = pytest.importorskip("photutils.centroids", reason="photutils is a pinned test dependency")


def frame(rng, n_side=4, cell=32, sigma=1.8, peak=2000.0, bg=100.0, noise=0.0):
    from math import erf, sqrt

    def frac(c, mu):
        return 0.5 * (erf((c + 0.5 - mu) / (sqrt(2) * sigma)) - erf((c - 0.5 - mu) / (sqrt(2) * sigma)))

    w = h = n_side * cell
    img = np.full((h, w), bg)
    truth = []
    for j in range(n_side):
        for i in range(n_side):
            x0 = i * cell + cell / 2 - 0.5 + rng.uniform(-0.5, 0.5)
            y0 = j * cell + cell / 2 - 0.5 + rng.uniform(-0.5, 0.5)
            fx = np.array([frac(c, x0) for c in range(w)])
            fy = np.array([frac(r, y0) for r in range(h)])
            img = img + peak * 2 * np.pi * sigma**2 * np.outer(fy, fx)
            truth.append((x0, y0))
    if noise:
        img = img + rng.normal(0, noise, img.shape)
    return np.clip(np.round(img), 0, 65535).astype(np.uint16), np.array(truth), cell


def photutils_positions(img, truth, cell, bg):
    out = []
    for x0, y0 in truth:
        cx, cy = int(round(x0)), int(round(y0))
        half = 7
        cut = img[cy - half: cy + half + 1, cx - half: cx + half + 1].astype(float) - bg
        px, py = photutils_centroids.centroid_2dg(cut)
        out.append((px + cx - half, py + cy - half))
    return np.array(out)


@pytest.mark.parametrize("noise,tol", [(0.0, 0.01), (6.0, 0.05)])
def test_gaussian_spots_agree_with_centroid_2dg(noise, tol, measure):
    rng = np.random.default_rng(7)
    img, truth, cell = frame(rng, noise=noise)
    assert img.max() < 65535  # unsaturated
    s = spot.detect(img, "gauss")
    assert len(s) == len(truth)
    ours = np.stack([s["x"], s["y"]], axis=1)
    # spot sorts by (y, x): match to the truth order by nearest
    order = [int(np.argmin(np.hypot(*(ours - t).T))) for t in truth]
    ours = ours[order]
    theirs = photutils_positions(img, truth, cell, 100.0)
    diff = ours - theirs
    measure(
        f"noise {noise}: |spot - photutils| max {np.abs(diff).max():.5f} px, mean {diff.mean(axis=0)}; "
        f"spot rmse vs truth {np.sqrt(((ours - truth) ** 2).mean()):.5f}, photutils {np.sqrt(((theirs - truth) ** 2).mean()):.5f}"
    )
    assert np.abs(diff).max() < tol
