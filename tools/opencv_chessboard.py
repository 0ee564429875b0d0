#!/usr/bin/env python3
"""Compare `vbhas calib detect` with OpenCV's findChessboardCorners + cornerSubPix
(11x11, 30 iterations, eps 0.001), by hand (pip opencv-python-headless; not a
test dependency). Usage: tools/opencv_chessboard.py VBHAS IMG... [--board 9x6]"""
import json, subprocess, sys, time
import cv2, numpy as np

args = sys.argv[1:]
board = "9x6"
if "--board" in args:
    i = args.index("--board"); board = args[i + 1]; del args[i:i + 2]
vbhas, images = args[0], args[1:]
cols, rows = map(int, board.split("x"))
out = subprocess.run([vbhas, "-q", "calib", "detect", *images, "--board", board, "--json"],
                     capture_output=True, text=True, check=True)
ours = {im["path"]: im for im in json.loads(out.stdout)["images"]}
crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 0.001)
for path in images:
    g = cv2.imread(path, cv2.IMREAD_GRAYSCALE)
    t0 = time.perf_counter()
    ok, c = cv2.findChessboardCorners(g, (cols, rows))
    if ok:
        c = cv2.cornerSubPix(g, c, (11, 11), (-1, -1), crit)
    ms = 1e3 * (time.perf_counter() - t0)
    mine = ours[path]
    if not ok or not mine["found"]:
        print(f"{path}: opencv found={ok}, vbhas found={mine['found']}"); continue
    cv = c.reshape(-1, 2).astype(float)
    me = np.array(mine["corners"], float)
    # OpenCV's order may start from another corner: match each of ours to
    # its nearest OpenCV corner (a one-to-one match is checked).
    d = np.linalg.norm(me[:, None, :] - cv[None, :, :], axis=2)
    nn = d.argmin(axis=1)
    assert len(set(nn)) == len(nn), "not one-to-one"
    e = d[np.arange(len(me)), nn]
    print(f"{path}: {len(me)} corners (opencv {len(cv)}), mean diff {e.mean():.4f} px, "
          f"max {e.max():.4f} px; opencv detect+subpix {ms:.1f} ms")
