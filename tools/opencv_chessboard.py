#!/usr/bin/env python3
"""Compare `vbhas calib detect` with OpenCV's findChessboardCorners + cornerSubPix
(30 iterations, eps 0.001) with winSize 11x11 and with the window vbhas chose,
by hand (pip opencv-python-headless; not a test dependency).
Usage: tools/opencv_chessboard.py VBHAS IMG... [--board 9x6] [--time]
(--time: median of 200 runs of OpenCV's detection + refinement per image.)"""
import json, subprocess, sys, tempfile, time
import cv2, numpy as np

args = sys.argv[1:]
board = "9x6"
timing = "--time" in args
if timing:
    args.remove("--time")
if "--board" in args:
    i = args.index("--board"); board = args[i + 1]; del args[i:i + 2]
vbhas, images = args[0], args[1:]
cols, rows = map(int, board.split("x"))
def detect(extra):
    out = subprocess.run([vbhas, "-q", "calib", "detect", *images, "--board", board, "--json",
                          *extra], capture_output=True, text=True, check=True)
    return {im["path"]: im for im in json.loads(out.stdout)["images"]}

ours = detect([])
# vbhas set up as OpenCV's cornerSubPix (no smoothing, squared weights, no
# light correction): checks the port itself.
with tempfile.NamedTemporaryFile("w", suffix=".json", delete=False) as f:
    json.dump({"subpix_sigma_px": 0, "subpix_squared_weights": True,
               "subpix_light_correction": False}, f)
like = detect(["--params", f.name])
crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 0.001)
for path in images:
    g = cv2.imread(path, cv2.IMREAD_GRAYSCALE)
    t0 = time.perf_counter()
    ok, c0 = cv2.findChessboardCorners(g, (cols, rows))
    mine = ours[path]
    if not ok or not mine["found"]:
        print(f"{path}: opencv found={ok}, vbhas found={mine['found']}"); continue
    me = np.array(mine["corners"], float)
    for win in sorted({11, mine["subpix_half_window_px"]}):
        t0 = time.perf_counter()
        ok, c0 = cv2.findChessboardCorners(g, (cols, rows))
        c = cv2.cornerSubPix(g, c0.copy(), (win, win), (-1, -1), crit)
        ms = 1e3 * (time.perf_counter() - t0)
        cv = c.reshape(-1, 2).astype(float)
        # OpenCV's order may start from another corner: match each of ours
        # to its nearest OpenCV corner (one-to-one is checked).
        d = np.linalg.norm(me[:, None, :] - cv[None, :, :], axis=2)
        nn = d.argmin(axis=1)
        assert len(set(nn)) == len(nn), "not one-to-one"
        e = d[np.arange(len(me)), nn]
        lk = np.array(like[path]["corners"], float)
        el = np.linalg.norm(lk[:, None, :] - cv[None, :, :], axis=2).min(axis=1)
        print(f"{path}: {len(me)} corners (opencv {len(cv)}), opencv winSize {win} "
              f"(vbhas {mine['subpix_half_window_px']}): mean diff {e.mean():.4f} px, "
              f"max {e.max():.4f} px (OpenCV-like settings: mean {el.mean():.4f}, "
              f"max {el.max():.4f}); opencv detect+subpix {ms:.1f} ms")
    if timing:
        win = mine["subpix_half_window_px"]
        default_threads = cv2.getNumThreads()
        for threads in (default_threads, 1):
            cv2.setNumThreads(threads)
            runs = []
            for _ in range(200):
                t0 = time.perf_counter()
                ok, c0 = cv2.findChessboardCorners(g, (cols, rows))
                cv2.cornerSubPix(g, c0, (win, win), (-1, -1), crit)
                runs.append(time.perf_counter() - t0)
            print(f"{path}: opencv findChessboardCorners + cornerSubPix (winSize {win}), "
                  f"median of 200: {1e3 * sorted(runs)[100]:.2f} ms, {threads} thread(s)")
        cv2.setNumThreads(default_threads)
