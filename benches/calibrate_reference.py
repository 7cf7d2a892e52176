#!/usr/bin/env python3
"""OpenCV's own stereo calibration sample, as a reference for the time and the
result of `planrun camera calibrate` on the same folder of checkerboard pairs
(docs/benchmarks.md, "Stereo calibration"). Not part of the test suite.

    python3 -m venv /tmp/cv-venv && /tmp/cv-venv/bin/pip install opencv-python-headless
    /tmp/cv-venv/bin/python benches/calibrate_reference.py DIR --board 9x6 --square 20 \
        [--compare planrun.yml ...]

It pairs images as planrun does (NNNN_left.png / NNNN_right.png, left_01.jpg /
right_01.jpg, left01.png / right01.png), then per image cv2.findChessboardCorners
(the default flags: adaptive threshold, normalised image) and cv2.cornerSubPix,
cv2.calibrateCamera per camera and cv2.stereoCalibrate with CALIB_FIX_INTRINSIC,
and prints each stage's time, the intrinsics, T and the RMS reprojection error.
With --harden DST, it writes a harder copy of DIR instead (a rendered set of
`planrun render --boards --pairs 25`): optical blur, lower contrast,
vignetting, sensor noise, JPEG named left_01.jpg / right_01.jpg, and pair 13's
right image shifted so that the board leaves the frame.
With --compare, it prints the same figures of calibration files (planrun's,
`planrun render --boards`' true_calib.yaml) and how far each is from OpenCV's.
"""

import argparse
import re
import sys
import time
from pathlib import Path

import cv2
import numpy as np

EXTS = (".png", ".jpg", ".jpeg")


def natural(p: Path):
    return [int(x) if x.isdigit() else x.lower() for x in re.split(r"(\d+)", p.name)]


def pairs(folder: Path):
    """The pairs `planrun camera calibrate` finds (drivers/stereo/src/pairs.rs)."""
    files = [p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in EXTS]
    out = []
    for p in files:
        at = p.name.lower().rfind("left")
        if at < 0:
            continue
        word = p.name[at : at + 4]
        right = "RIGHT" if word == "LEFT" else "Right" if word[0] == "L" else "right"
        name = p.name[:at] + right + p.name[at + 4 :]
        stem = Path(name).stem
        match = [f for f in files if f.name == name] or [f for f in files if f.stem == stem]
        if match:
            out.append((p, match[0]))
    if not out and (folder / "left").is_dir():
        for p in (folder / "left").iterdir():
            if p.suffix.lower() in EXTS and (folder / "right" / p.name).is_file():
                out.append((p, folder / "right" / p.name))
    return sorted(out, key=lambda lr: natural(lr[0]))


def harden(src: Path, dst: Path, cut_pair: int = 12):
    dst.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(3)
    for i, (lp, rp) in enumerate(pairs(src)):
        for side, p in (("left", lp), ("right", rp)):
            g = cv2.imread(str(p), cv2.IMREAD_GRAYSCALE).astype(np.float32)
            h, w = g.shape
            if i == cut_pair and side == "right":
                _, c = cv2.findChessboardCorners(g.astype(np.uint8), (9, 6))
                dx = w - c.reshape(-1, 2)[:, 0].max() + 60
                g = cv2.warpAffine(g, np.float32([[1, 0, dx], [0, 1, 0]]), (w, h), borderValue=40)
            g = cv2.GaussianBlur(g, (0, 0), 1.2)
            yy, xx = np.mgrid[0:h, 0:w]
            r2 = ((xx - w / 2) ** 2 + (yy - h / 2) ** 2) / (w / 2) ** 2
            g = g * 0.65 * (1 - 0.35 * r2) + 25 + rng.normal(0, 4, g.shape)
            out = dst / f"{side}_{i + 1:02}.jpg"
            cv2.imwrite(str(out), np.clip(g, 0, 255).astype(np.uint8), [cv2.IMWRITE_JPEG_QUALITY, 90])


def show(name, k1, k2, t, rms):
    print(f"{name}:")
    for cam, k in (("camera 1", k1), ("camera 2", k2)):
        print(f"  {cam}: fx {k[0, 0]:.2f} fy {k[1, 1]:.2f} cx {k[0, 2]:.2f} cy {k[1, 2]:.2f}")
    print("  T mm: " + " ".join(f"{v:.3f}" for v in t.ravel()))
    if rms is not None:
        print(f"  reprojection error {rms:.4f} px")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dir", type=Path)
    ap.add_argument("--board", default="9x6", help="inner corners COLSxROWS")
    ap.add_argument("--square", type=float, default=20.0, help="square side, mm")
    ap.add_argument("--compare", type=Path, nargs="*", default=[], help="calibration files")
    ap.add_argument("--harden", type=Path, metavar="DST", help="write a harder copy of DIR")
    a = ap.parse_args()
    if a.harden:
        harden(a.dir, a.harden)
        return 0
    cols, rows = (int(v) for v in a.board.split("x"))
    board = np.zeros((cols * rows, 3), np.float32)
    board[:, :2] = np.mgrid[0:cols, 0:rows].T.reshape(-1, 2) * a.square
    crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 0.001)

    t0 = time.perf_counter()
    ps = pairs(a.dir)
    obj, img1, img2, size = [], [], [], None
    for lp, rp in ps:
        found = []
        for p in (lp, rp):
            grey = cv2.imread(str(p), cv2.IMREAD_GRAYSCALE)
            size = grey.shape[::-1]
            ok, c = cv2.findChessboardCorners(grey, (cols, rows), None)
            if ok:
                c = cv2.cornerSubPix(grey, c, (11, 11), (-1, -1), crit)
            found.append(c if ok else None)
        if found[0] is None or found[1] is None:
            which = " and ".join(p.name for p, c in zip((lp, rp), found) if c is None)
            print(f"left out {lp.name} / {rp.name}: no board in {which}")
            continue
        obj.append(board)
        img1.append(found[0])
        img2.append(found[1])
    t1 = time.perf_counter()
    _, k1, d1, _, _ = cv2.calibrateCamera(obj, img1, size, None, None)
    _, k2, d2, _, _ = cv2.calibrateCamera(obj, img2, size, None, None)
    t2 = time.perf_counter()
    rms, k1, d1, k2, d2, r, t, _, _ = cv2.stereoCalibrate(
        obj, img1, img2, k1, d1, k2, d2, size, flags=cv2.CALIB_FIX_INTRINSIC
    )
    t3 = time.perf_counter()
    print(f"OpenCV {cv2.__version__}: {len(obj)} of {len(ps)} pairs")
    print(
        f"time: corners {t1 - t0:.2f} s, cameras {t2 - t1:.2f} s, "
        f"stereo {t3 - t2:.2f} s, total {t3 - t0:.2f} s"
    )
    show("OpenCV", k1, k2, t, rms)
    for f in a.compare:
        fs = cv2.FileStorage(str(f), cv2.FILE_STORAGE_READ)
        c1, c2, ct = (fs.getNode(n).mat() for n in ("K1", "K2", "T"))
        e = fs.getNode("reprojection_error_px")
        show(f.name, c1, c2, ct, None if e.empty() else e.real())
        worst = max(
            abs(c[i, j] / o[i, j] - 1)
            for c, o in ((c1, k1), (c2, k2))
            for i, j in ((0, 0), (1, 1), (0, 2), (1, 2))
        )
        print(
            f"  against OpenCV: K at most {100 * worst:.3f} % off, "
            f"|T - T_OpenCV| {np.linalg.norm(ct.ravel() - t.ravel()):.3f} mm"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
