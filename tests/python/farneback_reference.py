"""OpenCV's Farneback optical flow, the reference of simoun's own (tests/optical_flow.rs).

Usage:
  farneback_reference.py FRAMES.u8 COUNT HEIGHT WIDTH OUT.f32
      Reads COUNT grey frames (uint8, row-major [COUNT, HEIGHT, WIDTH]) and writes the flow
      of each consecutive pair, float32 [COUNT - 1, HEIGHT, WIDTH, 2], computed by
      cv2.calcOpticalFlowFarneback with pyr_scale 0.5, levels 3, winsize 15,
      iterations 3, poly_n 5, poly_sigma 1.2, flags 0 (OpenCV's tutorial values, which
      simoun's FarnebackParams default to).
  farneback_reference.py --time FRAMES.u8 COUNT HEIGHT WIDTH REPEATS
      Prints the milliseconds per pair (one thread, median of REPEATS timed passes over
      the pairs after one untimed pass): what `simoun bench env` sets beside ours.
"""
import sys
import time

import cv2
import numpy as np


def timed(path, count, height, width, repeats):
    frames = np.fromfile(path, dtype=np.uint8).reshape(count, height, width)
    cv2.setNumThreads(1)
    times = []
    for _ in range(repeats + 1):
        start = time.perf_counter()
        for i in range(count - 1):
            cv2.calcOpticalFlowFarneback(frames[i], frames[i + 1], None, 0.5, 3, 15, 3, 5, 1.2, 0)
        times.append((time.perf_counter() - start) * 1e3 / (count - 1))
    print(f"{np.median(times[1:]):.6f}")


def main():
    if sys.argv[1] == "--time":
        path, count, height, width, repeats = sys.argv[2:7]
        timed(path, int(count), int(height), int(width), int(repeats))
        return
    path, count, height, width, out = sys.argv[1:6]
    count, height, width = int(count), int(height), int(width)
    frames = np.fromfile(path, dtype=np.uint8).reshape(count, height, width)
    cv2.setNumThreads(1)
    flows = [
        cv2.calcOpticalFlowFarneback(frames[i], frames[i + 1], None, 0.5, 3, 15, 3, 5, 1.2, 0)
        for i in range(count - 1)
    ]
    np.stack(flows).astype(np.float32).tofile(out)


if __name__ == "__main__":
    main()
