"""Writing depth recordings as `ros2 bag record -s mcap` does, with the official
`mcap` and `mcap-ros2-support` libraries (the message definitions as rosbag2 stores
them), from a recording folder of FORMATS.md."""

import json
from pathlib import Path

import numpy as np
from mcap.writer import CompressionType
from mcap_ros2.writer import Writer
from PIL import Image as PILImage

SEP = "=" * 80 + "\n"
HEADER = "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n"
TIME = "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"
IMAGE = (
    "std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\n"
    "uint8 is_bigendian\nuint32 step\nuint8[] data\n" + SEP + HEADER + SEP + TIME
)
CAMERA_INFO = (
    "std_msgs/Header header\nuint32 height\nuint32 width\nstring distortion_model\n"
    "float64[] d\nfloat64[9] k\nfloat64[9] r\nfloat64[12] p\nuint32 binning_x\n"
    "uint32 binning_y\nRegionOfInterest roi\n" + SEP + HEADER + SEP + TIME + SEP
    + "MSG: sensor_msgs/RegionOfInterest\nuint32 x_offset\nuint32 y_offset\n"
    "uint32 height\nuint32 width\nbool do_rectify\n"
)


def read_folder(folder: Path):
    """(camera dict, [(stamp_ns, depth uint16 array, intensity array or None)])."""
    cam = json.loads((folder / "camera.json").read_text())
    names = sorted(p.name for p in (folder / "depth").glob("*.png"))
    stamps_file = folder / "timestamps.txt"
    if stamps_file.exists():
        stamps = [int(l) for l in stamps_file.read_text().split()]
    else:
        fps = cam.get("fps", 30.0)
        stamps = [round(i * 1e9 / fps) for i in range(len(names))]
    frames = []
    for i, n in enumerate(names):
        depth = np.array(PILImage.open(folder / "depth" / n)).astype(np.uint16)
        ip = folder / "intensity" / n
        inten = np.array(PILImage.open(ip)) if ip.exists() else None
        frames.append((stamps[i], depth, inten))
    return cam, frames


def image_msg(stamp_ns, frame_id, arr, encoding, *, big_endian=False, pad=0):
    h, w = arr.shape[:2]
    if big_endian:
        arr = arr.astype(arr.dtype.newbyteorder(">"))
    else:
        arr = arr.astype(arr.dtype.newbyteorder("<"))
    rows = arr.reshape(h, -1).view(np.uint8)
    if pad:
        rows = np.concatenate([rows, np.zeros((h, pad), np.uint8)], axis=1)
    return {
        "header": {"stamp": {"sec": stamp_ns // 10**9, "nanosec": stamp_ns % 10**9}, "frame_id": frame_id},
        "height": h,
        "width": w,
        "encoding": encoding,
        "is_bigendian": int(big_endian),
        "step": rows.shape[1],
        "data": rows.tobytes(),
    }


def write_bag(
    folder: Path,
    out: Path,
    *,
    ns="/camera/camera",
    depth_encoding="16UC1",
    compression=CompressionType.ZSTD,
    chunk_size=1024 * 1024,
    big_endian=False,
    pad=0,
    with_intensity=True,
    with_info=True,
    frames_limit=None,
    nan_every=0,
    intensity_offset_ns=0,
    intensity_every=1,
    distortion=("plumb_bob", [0.0] * 5),
):
    cam, frames = read_folder(folder)
    if frames_limit is not None:
        frames = frames[:frames_limit]
    with open(out, "wb") as f:
        w = Writer(f, chunk_size=chunk_size, compression=compression)
        img = w.register_msgdef("sensor_msgs/msg/Image", IMAGE)
        info = w.register_msgdef("sensor_msgs/msg/CameraInfo", CAMERA_INFO)
        fid = "camera_depth_optical_frame"
        k = [cam["fx"], 0.0, cam["cx"], 0.0, cam["fy"], cam["cy"], 0.0, 0.0, 1.0]
        for i, (t, depth, inten) in enumerate(frames):
            stamp = {"sec": t // 10**9, "nanosec": t % 10**9}
            if with_info:
                w.write_message(
                    f"{ns}/depth/camera_info",
                    info,
                    {
                        "header": {"stamp": stamp, "frame_id": fid},
                        "height": cam["height"],
                        "width": cam["width"],
                        "distortion_model": distortion[0],
                        "d": list(distortion[1]),
                        "k": k,
                        "r": [1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0],
                        "p": k[:3] + [0.0] + k[3:6] + [0.0] + k[6:] + [0.0],
                        "binning_x": 0,
                        "binning_y": 0,
                        "roi": {"x_offset": 0, "y_offset": 0, "height": 0, "width": 0, "do_rectify": False},
                    },
                    log_time=t,
                )
            if depth_encoding == "32FC1":
                d = depth.astype(np.float32) * np.float32(cam.get("depth_unit_m", 0.001))
                d[depth == 0] = np.nan
                if nan_every and i % nan_every == 0:
                    d[:, : d.shape[1] // 2] = np.nan
                msg = image_msg(t, fid, d, "32FC1", big_endian=big_endian, pad=pad)
            else:
                msg = image_msg(t, fid, depth, depth_encoding, big_endian=big_endian, pad=pad)
            w.write_message(f"{ns}/depth/image_rect_raw", img, msg, log_time=t)
            if with_intensity and inten is not None and i % intensity_every == 0:
                if inten.ndim == 3:
                    enc = "rgb8"
                elif inten.dtype == np.uint16 or inten.dtype == np.int32:
                    inten = inten.astype(np.uint16)
                    enc = "mono16"
                else:
                    enc = "mono8"
                ti = t + intensity_offset_ns
                w.write_message(
                    f"{ns}/infra1/image_rect_raw",
                    img,
                    image_msg(ti, fid, inten, enc, big_endian=big_endian, pad=pad),
                    log_time=max(ti, 0),
                )
        w.finish()
    return cam, len(frames)
