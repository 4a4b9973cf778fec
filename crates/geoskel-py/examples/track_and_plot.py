"""Track a recording (a folder or a ROS 2 MCAP file) and plot the joints' paths.

    python examples/track_and_plot.py [RECORDING] [--out joints.png] [--joints left_hand,right_hand]

Without a recording it tracks the repository's bundled fixture.
"""

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import geoskel

HERE = Path(__file__).resolve().parent
DEFAULT = HERE.parents[2] / "fixtures" / "tof_average_wave"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("recording", nargs="?", default=str(DEFAULT))
    ap.add_argument("--out", default="joints.png")
    ap.add_argument("--joints", default="head,left_hand,right_hand,left_foot,right_foot")
    args = ap.parse_args()

    rec = geoskel.open_recording(args.recording)
    tracker = geoskel.Tracker(rec.camera, background=rec.background)
    names = args.joints.split(",")
    rows = [geoskel.JOINT_NAMES.index(n) for n in names]
    times, paths = [], []
    for frame in rec:
        pose = tracker.track(frame.depth, frame.intensity, stamp_ns=frame.stamp_ns)
        times.append(frame.stamp_ns * 1e-9)
        # NaN while not tracking, so that the plot shows the gaps.
        paths.append(pose.joints[rows] if pose.joints is not None else np.full((len(rows), 3), np.nan))
    t = np.array(times) - times[0]
    p = np.stack(paths)  # (frames, joints, 3)

    fig, axes = plt.subplots(3, 1, sharex=True, figsize=(9, 7))
    for k, axis in enumerate("xyz"):
        for j, name in enumerate(names):
            axes[k].plot(t, p[:, j, k], label=name)
        axes[k].set_ylabel(f"{axis} (m)")
        axes[k].grid(alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("time (s)")
    tracked = np.isfinite(p[:, 0, 0]).mean()
    fig.suptitle(f"{Path(args.recording).name}: {len(t)} frames, {100 * tracked:.0f}% tracked (camera frame: x right, y down, z forward)")
    fig.tight_layout()
    fig.savefig(args.out, dpi=110)
    print(f"{len(t)} frames, {100 * tracked:.1f}% tracked; plot written to {args.out}")


if __name__ == "__main__":
    main()
