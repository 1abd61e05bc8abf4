#!/usr/bin/env python3
"""The same per-frame steps as beadscope's pipeline, as a Python program of OpenCV calls:
the baseline that docs/performance.md compares beadscope's end-to-end speed against.

    python3 benches/opencv_pipeline.py FRAMES_DIR CONFIG.toml [--repeat 3]

Decodes every frame (cv2.imread), takes the ROI, converts to gray, Gaussian blur, adaptive
threshold of eq. 5.1 (factor × band mean), Canny, HoughLines in the θ window, angle filter
and merge, nearest edge pair on the measuring line. It prints frames/s of the best of
`--repeat` passes. OpenCV uses its own threads (cv2.getNumThreads()); the numbers in
docs/performance.md were taken with both cores available, as for beadscope.
Needs `pip install -r fixtures/opencv/requirements.txt`.
"""
import argparse
import glob
import math
import os
import time
import tomllib

import cv2
import numpy as np


def measure(img, cfg):
    roi = cfg["roi"]
    m = cfg["measure"]
    x0, y0, w, h = roi["x"], roi["y"], roi["width"], roi["height"]
    crop = img[y0:y0 + h, x0:x0 + w]
    if crop.ndim == 3:
        crop = cv2.cvtColor(crop, cv2.COLOR_BGR2GRAY)
    if crop.dtype != np.uint8:
        lo, hi = np.percentile(crop, [0.5, 99.5])
        crop = np.clip((crop.astype(np.float32) - lo) * (255.0 / max(hi - lo, 1e-6)), 0, 255).astype(np.uint8)
    smooth = cv2.GaussianBlur(crop, (5, 5), 1.0)
    phi = math.radians(m["travel_direction_deg"])
    cx, cy = m["c0_px"][0] - x0, m["c0_px"][1] - y0
    ys, xs = np.mgrid[0:h, 0:w]
    band = np.abs((xs - cx) * math.cos(phi) + (ys - cy) * math.sin(phi)) <= 20.0
    t = 1.3 * float(smooth[band].mean())
    mask = np.where(smooth > t, 255, 0).astype(np.uint8)
    edges = cv2.Canny(mask, 50, 150)
    theta_c = (phi - math.pi / 2 + math.pi / 2) % math.pi - math.pi / 2
    win = math.radians(10)
    extent = min(w / max(abs(math.cos(phi)), 1e-9), h / max(abs(math.sin(phi)), 1e-9))
    lines = cv2.HoughLines(edges, 1, math.radians(0.5), int(0.2 * extent), min_theta=theta_c - win,
                           max_theta=theta_c + win)
    if lines is None:
        return None
    groups = []
    for rho, theta in lines.reshape(-1, 2)[:32]:
        for g in groups:
            if abs(g[0][0] - rho) < 4 and abs(g[0][1] - theta) < math.radians(3):
                g.append((rho, theta))
                break
        else:
            groups.append([(rho, theta)])
    n = (math.cos(theta_c), math.sin(theta_c))
    neg, pos = None, None
    for g in groups:
        rho, theta = np.mean(g, axis=0)
        nt = (math.cos(theta), math.sin(theta))
        den = n[0] * nt[0] + n[1] * nt[1]
        if abs(den) < 1e-6:
            continue
        tt = (rho - (cx * nt[0] + cy * nt[1])) / den
        if tt < 0 and (neg is None or tt > neg):
            neg = tt
        elif tt > 0 and (pos is None or tt < pos):
            pos = tt
    return None if neg is None or pos is None else pos - neg


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("frames")
    ap.add_argument("config")
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    with open(a.config, "rb") as f:
        cfg = tomllib.load(f)
    files = sorted(glob.glob(os.path.join(a.frames, "*.png")))
    best = 0.0
    for _ in range(a.repeat):
        start = time.perf_counter()
        widths = [measure(cv2.imread(p, cv2.IMREAD_UNCHANGED), cfg) for p in files]
        fps = len(files) / (time.perf_counter() - start)
        best = max(best, fps)
    valid = sum(w is not None for w in widths)
    print(f"{len(files)} frames, {valid} with an edge pair, best {best:.1f} frames/s "
          f"(OpenCV {cv2.__version__}, {cv2.getNumThreads()} threads)")


if __name__ == "__main__":
    main()
