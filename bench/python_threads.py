#!/usr/bin/env python3
"""Is the GIL really released? measure_gear on 8 synthetic frames from 1 and from 2 Python
threads (the detector itself single-threaded, OpenCV single-threaded), as frames per second.

    PYTHONPATH=build/python /usr/bin/python3 bench/python_threads.py [--frames 8] [--repeats 3]

Target (issue 5): 2 threads ≥ 1.7× the throughput of 1 thread on a machine with 2 free cores.
"""

from __future__ import annotations

import argparse
import os
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import numpy.typing as npt

import circlemetry as cm


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=8)
    parser.add_argument("--repeats", type=int, default=5, help="best of N timings per setting")
    args = parser.parse_args()
    try:
        import cv2  # the same libopencv as the module: keep OpenCV's own pool out of the way

        cv2.setNumThreads(1)
    except ImportError:
        pass

    camera = cm.preset_camera("paper_mild_quarter")
    gear = cm.GearSpec(addendum_diameter_mm=120.0, teeth=40)  # teeth large enough at 1/4 scale
    poses = cm.sample_gear_poses(camera, gear, args.frames, seed=7, distance_mm=500.0, tilt_deg=5.0)
    frames = [cm.render_gear_frame(camera, gear, p, noise_dn=1.0, seed=i, frame_index=i)[0]
              for i, p in enumerate(poses)]

    def measure(image: npt.NDArray[np.uint8] | npt.NDArray[np.uint16]) -> bool:
        return cm.measure_gear(image, camera, gear, threads=1).ok

    def run(threads: int) -> tuple[float, float]:
        """Best frames/s, and the CPU cores busy in that run (process CPU time / wall time):
        about `threads` when the GIL is released, about 1 when it is not, whatever the load."""
        best, cores = float("inf"), 0.0
        for _ in range(args.repeats):
            start, cpu = time.perf_counter(), time.process_time()
            with ThreadPoolExecutor(max_workers=threads) as pool:
                ok = list(pool.map(measure, frames))
            wall = time.perf_counter() - start
            if wall < best:
                best, cores = wall, (time.process_time() - cpu) / wall
            if not all(ok):
                raise SystemExit(f"python_threads: {ok.count(False)} frames failed to measure")
        return len(frames) / best, cores

    (fps1, cores1), (fps2, cores2) = run(1), run(2)
    load = os.getloadavg()[0]
    print(f"python_threads: measure_gear on {len(frames)} frames {camera.image_size}, "
          f"{os.cpu_count()} CPUs (load average {load:.1f}), best of {args.repeats}")
    print(f"{'python threads':>15} {'frames/s':>10} {'speed-up':>9} {'cores busy':>11}")
    print(f"{1:>15} {fps1:10.2f} {1.0:9.2f} {cores1:11.2f}")
    print(f"{2:>15} {fps2:10.2f} {fps2 / fps1:9.2f} {cores2:11.2f}   (target speed-up >= 1.70)")
    return 0 if fps2 / fps1 >= 1.7 else 1


if __name__ == "__main__":
    raise SystemExit(main())
