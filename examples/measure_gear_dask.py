#!/usr/bin/env python3
"""Measure gear frames on many workers with Dask distributed (docs/scaling.md).

Each frame is one task: the worker reads the frame from its path itself, measures it with
circlemetry.measure_gear on a bounded number of threads and sends back the frame's JSON record.
The results are written as JSON Lines in input order, atomically, and the run prints frames/s.

    PYTHONPATH=build/python /usr/bin/python3 examples/measure_gear_dask.py \\
        --camera camera.json --gear gear.yaml --workers 2 --out results.jsonl frames/
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import pathlib
import sys
import tempfile
import time
from typing import Any

# The same extensions measure_gear's CLI takes from a directory (tools/cli_common.cc).
IMAGE_EXTENSIONS = {".png", ".pgm", ".ppm", ".tif", ".tiff", ".jpg", ".jpeg", ".bmp"}

EXAMPLES = """\
examples:
  # a LocalCluster of 2 worker processes, 1 measurement thread each (workers x threads <= cores)
  PYTHONPATH=build/python /usr/bin/python3 examples/measure_gear_dask.py \\
      --camera camera.json --gear gear.yaml --workers 2 --threads 1 --out results.jsonl frames/

  # an existing cluster (every worker must import circlemetry and see the same paths), e.g.
  #   dask-scheduler  and, on each machine,  dask-worker --nworkers 4 --nthreads 1 HOST:8786
  PYTHONPATH=build/python /usr/bin/python3 examples/measure_gear_dask.py \\
      --scheduler tcp://HOST:8786 --threads 4 --camera camera.json --gear gear.yaml \\
      --out results.jsonl /shared/frames/*.png

Exit code: 0 when every frame was measured, 1 if any frame failed (it has an entry with
ok: false and an error naming the file), 2 for bad arguments, an unreadable camera/gear, or
workers that cannot be started, reached or made to import circlemetry.
"""


def failure_record(frame: str, error: str) -> dict[str, Any]:
    """A frame that could not be measured: the keys of measure_gear's failure line
    (metrology/src/gear_report.cc, GearFailureJsonLine)."""
    return {"frame": frame, "ok": False, "error": error, "center_mm": None, "normal": None,
            "center_px": None, "ellipse": None, "corners_used": 0}


def measure_frame(path: str, frame: str, camera_path: str, gear_path: str, threads: int,
                  compute_covariance: bool) -> dict[str, Any]:
    """One task, run on a worker: read the frame at ``path`` (absolute), measure it, return
    plain data; ``frame`` is the path as the user gave it, which the record and errors name.

    The worker opens the frame from its path, so only a path and a small dict travel through
    the scheduler, never the 64.5 Mpx image. It returns the result's JSON record (a dict of
    numbers and strings) rather than the GearResult: GearResult holds the C++ GearMeasurement,
    which does not pickle (nor does GearSpec, hence the gear goes by path too). JSON doubles
    round-trip exactly, so the numbers are the measurement's own, to the last bit.
    """
    import cv2  # imported on the worker
    import circlemetry as cm

    try:
        # Bound every thread pool the measurement touches, so workers x threads <= cores.
        cm.set_threads(threads)
        cv2.setNumThreads(threads)
        # Reloaded per task: < 1 ms against the frame's decode, and the worker keeps no state.
        camera = cm.Camera.load(camera_path)
        gear = cm.GearSpec.load(gear_path)
        # The CLI's loader: gray, the file's bit depth, an InputError naming the file.
        image = cm.load_image(path)
        result = cm.measure_gear(image, camera, gear, frame=frame, threads=threads,
                                 compute_covariance=compute_covariance)
        return result.to_dict()
    except Exception as e:  # a bad frame is reported and the batch goes on
        message = str(e) if frame in str(e) else f"{frame}: {e}"
        return failure_record(frame, message)


def warm_up() -> None:
    import cv2  # noqa: F401
    import circlemetry  # noqa: F401


def where_wanted(args: argparse.Namespace) -> str:
    if args.scheduler:
        return f"scheduler {args.scheduler}"
    return f"LocalCluster of {args.workers} workers"


def collect_frames(inputs: list[str], parser: argparse.ArgumentParser) -> list[str]:
    """The frame paths in order: files as given (a missing one still gets its error entry),
    directories contribute their images sorted by name."""
    frames: list[str] = []
    for item in inputs:
        p = pathlib.Path(item)
        if p.is_dir():
            found = sorted(str(f) for f in p.iterdir()
                           if f.is_file() and f.suffix.lower() in IMAGE_EXTENSIONS)
            if not found:
                parser.error(f"{item}: directory has no images ({', '.join(sorted(IMAGE_EXTENSIONS))})")
            frames.extend(found)
        else:
            frames.append(str(p))
    return frames


def write_jsonl_atomic(path: pathlib.Path, records: list[dict[str, Any]]) -> None:
    """Temp file in the same directory, fsync, rename: readers see the old file or the whole
    new one, never a half-written one."""
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        umask = os.umask(0)
        os.umask(umask)
        os.fchmod(fd, 0o666 & ~umask)  # mkstemp's 0600 would make the results private
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            for r in records:
                f.write(json.dumps(r, allow_nan=True) + "\n")
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def parse_args(argv: list[str] | None) -> tuple[argparse.Namespace, argparse.ArgumentParser]:
    parser = argparse.ArgumentParser(
        prog="measure_gear_dask.py",
        description="Maps circlemetry.measure_gear over gear frames with Dask distributed: a\n"
                    "LocalCluster of --workers processes, or the cluster at --scheduler. Each\n"
                    "worker reads its frames from their paths and measures one frame at a time\n"
                    "on --threads threads. Results: one JSON line per frame (measure_gear's\n"
                    "keys), in input order, and frames/s. See docs/scaling.md.",
        epilog=EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("frames", nargs="+", metavar="FRAME|DIR",
                        help="gear frames, or directories of frames (sorted by name)")
    parser.add_argument("--camera", required=True, metavar="FILE",
                        help="calibrated camera (camera.json, OpenCV YAML, .cameramodel, ...)")
    parser.add_argument("--gear", required=True, metavar="FILE", help="gear.yaml")
    parser.add_argument("--out", required=True, metavar="FILE",
                        help="results.jsonl, written atomically when every frame is done")
    parser.add_argument("--workers", type=int, default=None, metavar="N",
                        help="LocalCluster worker processes (default: the machine's cores / --threads)")
    parser.add_argument("--threads", type=int, default=None, metavar="T",
                        help="measurement threads per worker (default: cores / workers for a "
                             "LocalCluster, 1 with --scheduler)")
    parser.add_argument("--scheduler", metavar="ADDRESS",
                        help="connect to this Dask scheduler instead of starting a LocalCluster")
    parser.add_argument("--no-covariance", action="store_true",
                        help="skip the first-order uncertainty (faster)")
    args = parser.parse_args(argv)

    cores = len(os.sched_getaffinity(0))  # the cores this process may use
    if args.threads is not None and args.threads < 1:
        parser.error(f"--threads must be >= 1, got {args.threads}")
    if args.workers is not None and args.workers < 1:
        parser.error(f"--workers must be >= 1, got {args.workers}")
    if args.scheduler:
        if args.workers is not None:
            parser.error("--workers starts a LocalCluster; it cannot be used with --scheduler")
        args.threads = args.threads or 1
    else:
        if args.workers is None:
            args.workers = max(1, cores // (args.threads or 1))
        if args.threads is None:
            args.threads = max(1, cores // args.workers)
        if args.workers * args.threads > cores:
            print(f"measure_gear_dask: warning: {args.workers} workers x {args.threads} threads > "
                  f"{cores} cores: the threads will compete", file=sys.stderr)
    return args, parser


def main(argv: list[str] | None = None) -> int:
    args, parser = parse_args(argv)
    import circlemetry as cm

    # Camera and gear are checked here, once, so a wrong file stops the run before any work.
    for option, path, load in (("--camera", args.camera, cm.Camera.load),
                               ("--gear", args.gear, cm.GearSpec.load)):
        try:
            load(path)
        except Exception as e:
            parser.error(f"{option} {path}: {e}")
    out = pathlib.Path(args.out)
    if out.is_dir() or not out.parent.is_dir():
        parser.error(f"--out {out}: must be a file in an existing directory")
    frames = collect_frames(args.frames, parser)
    if str(out.resolve()) in {str(pathlib.Path(f).resolve()) for f in frames}:
        parser.error(f"--out {out}: is one of the frames")
    # Workers may run elsewhere or in another directory: give them absolute paths.
    camera_path, gear_path = (str(pathlib.Path(p).resolve()) for p in (args.camera, args.gear))

    try:
        # Typed as Any: distributed 2022.12 ships without annotations (mypy --strict).
        distributed: Any = importlib.import_module("distributed")
    except ImportError as e:
        parser.error(f"needs Dask distributed (Debian: apt-get install python3-distributed): {e}")

    t0 = time.perf_counter()
    cluster = client = None
    where = where_wanted(args)
    try:
        if args.scheduler:
            client = distributed.Client(args.scheduler, timeout="20s")
            client.wait_for_workers(1, timeout=20)
        else:
            # One task at a time per worker process (threads_per_worker=1): the parallelism
            # inside a frame is circlemetry's own pool, bounded by --threads.
            cluster = distributed.LocalCluster(n_workers=args.workers, threads_per_worker=1,
                                               processes=True, dashboard_address=None,
                                               silence_logs=40)
            client = distributed.Client(cluster)
        # Import the module on every worker before the clock starts: frames/s is the steady
        # state, and a worker that cannot import circlemetry stops the run here.
        client.run(warm_up)
    except Exception as e:
        for c in (client, cluster):
            if c is not None:
                c.close()
        print(f"measure_gear_dask: error: cannot start the workers "
              f"({where}): {type(e).__name__}: {e}", file=sys.stderr)
        return 2
    t_cluster = time.perf_counter() - t0
    try:
        t1 = time.perf_counter()
        futures = client.map(measure_frame, [str(pathlib.Path(f).absolute()) for f in frames],
                             frames,
                             camera_path=camera_path, gear_path=gear_path, threads=args.threads,
                             compute_covariance=not args.no_covariance, pure=False)
        records: list[dict[str, Any]] = []
        for frame, future in zip(frames, futures):
            try:
                record = future.result()
            except Exception as e:  # the task itself failed (e.g. its worker died on it)
                record = failure_record(frame, f"{frame}: task failed: {type(e).__name__}: {e}")
            records.append(record)
        elapsed = time.perf_counter() - t1
    finally:
        client.close()
        if cluster is not None:
            cluster.close()

    write_jsonl_atomic(out, records)
    failed = sum(not r["ok"] for r in records)
    for r in records:
        if not r["ok"]:
            print(f"measure_gear_dask: {r['frame']}: FAILED: {r['error']}", file=sys.stderr)
    print(f"measure_gear_dask: {len(frames)} frames ({len(frames) - failed} ok, {failed} failed) "
          f"on {where}, {args.threads} thread(s) each: {elapsed:.3f} s, "
          f"{len(frames) / elapsed:.2f} frames/s (cluster start {t_cluster:.2f} s); wrote {out}")
    return 1 if failed else 0


if __name__ == "__main__":  # the guard matters: Dask's worker processes re-import this file
    sys.exit(main())
