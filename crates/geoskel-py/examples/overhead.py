"""The cost of calling the tracker from Python, per frame, over the Rust call.

    python examples/overhead.py [RECORDING] [--repeat N]

Each frame is tracked from Python; the Rust call's own time is the pose's
`timings["total"]` (measured inside Tracker::track), the Python call's the wall time
around `tracker.track(...)` (argument checks, the GIL released and taken back, the
Pose object). Prints the median of both and the overhead, absolute and relative.
"""

import argparse
import time
from pathlib import Path

import numpy as np

import geoskel

DEFAULT = Path(__file__).resolve().parents[3] / "fixtures" / "kinect_short_kick"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("recording", nargs="?", default=str(DEFAULT))
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    rec = geoskel.open_recording(args.recording)
    frames = list(rec)
    rust, py = [], []
    for _ in range(args.repeat):
        tracker = geoskel.Tracker(rec.camera, background=rec.background)
        for f in frames:
            t0 = time.perf_counter_ns()
            pose = tracker.track(f.depth, f.intensity, stamp_ns=f.stamp_ns)
            t1 = time.perf_counter_ns()
            if pose.state == "tracking":
                py.append((t1 - t0) / 1000.0)
                rust.append(float(pose.timings["total"]))
    r, p = np.median(rust), np.median(py)
    over = np.median(np.array(py) - np.array(rust))
    print(f"{Path(args.recording).name}: {len(rust)} tracked frames")
    print(f"Rust call (timings['total']) median {r:.0f} us; Python call median {p:.0f} us")
    print(f"overhead median {over:.1f} us per frame = {100 * over / r:.2f}% of the Rust call")


if __name__ == "__main__":
    main()
