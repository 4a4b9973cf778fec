"""ROS 2 MCAP in and out of `track`, checked with the official `mcap` and
`mcap-ros2-support` readers and writers (issue 6). TRACK is the binary to run."""

import json
import os
import subprocess
from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap.writer import CompressionType
from mcap_ros2.decoder import DecoderFactory

from ros2_bag import write_bag

ROOT = Path(__file__).resolve().parents[2]
TRACK = os.environ.get("TRACK", str(ROOT / "target" / "release" / "track"))
FIXTURES = [ROOT / "fixtures" / "tof_average_wave", ROOT / "fixtures" / "kinect_short_kick"]


def track(*args, check=True):
    r = subprocess.run([TRACK, *map(str, args)], capture_output=True, text=True, timeout=600)
    if check and r.returncode != 0:
        raise AssertionError(f"track {args} -> {r.returncode}\n{r.stdout}\n{r.stderr}")
    return r


def lines(p):
    return [json.loads(l) for l in Path(p).read_text().splitlines()]


def folder_poses(folder, tmp_path):
    out = tmp_path / "folder.jsonl"
    track(folder, "--out", out, "--no-timings", "--quiet")
    return lines(out)


@pytest.mark.parametrize("folder", FIXTURES, ids=lambda p: p.name)
@pytest.mark.parametrize(
    "variant",
    [
        dict(),
        dict(compression=CompressionType.LZ4),
        dict(compression=CompressionType.NONE, chunk_size=0),
        dict(depth_encoding="32FC1"),
        dict(big_endian=True, pad=6),
    ],
    ids=["zstd", "lz4", "unchunked", "32FC1", "big-endian-padded"],
)
def test_mcap_poses_equal_the_folders(folder, variant, tmp_path):
    bag = tmp_path / "in.mcap"
    write_bag(folder, bag, **variant)
    out = tmp_path / "out.mcap"
    jl = tmp_path / "out.jsonl"
    bg = folder / "background.png"
    track(bag, "--out", jl, "--no-timings", "--quiet", "--background", bg)
    track(bag, "--out", out, "--no-timings", "--quiet", "--background", bg)
    want = folder_poses(folder, tmp_path)
    got = lines(jl)
    assert len(got) == len(want)
    for a, b in zip(got, want):
        assert a == b
    # The MCAP output, read back with the official readers: the same poses on
    # /geoskel/pose, and markers RViz and Foxglove decode.
    with open(out, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        assert header.profile == "ros2"
        summary = reader.get_summary()
        topics = {c.topic: c for c in summary.channels.values()}
        assert topics["/geoskel/pose"].message_encoding == "json"
        assert summary.schemas[topics["/geoskel/pose"].schema_id].encoding == "jsonschema"
        poses = []
        for _s, ch, m in reader.iter_messages(topics=["/geoskel/pose"]):
            poses.append(json.loads(m.data))
    assert poses == want
    with open(out, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        n = 0
        for _s, ch, m, dec in reader.iter_decoded_messages(topics=["/geoskel/markers"]):
            p = want[n]
            assert m.log_time == p["stamp_ns"]
            if p["state"] == "tracking":
                joints = dec.markers[0]
                assert joints.type == 7 and joints.header.frame_id == "camera_depth_optical_frame"
                assert len(joints.points) == 16
                pel = p["joints"]["pelvis"]
                assert abs(joints.points[0].x - pel[0]) < 1e-6 and abs(joints.points[0].z - pel[2]) < 1e-6
                assert dec.markers[1].type == 5 and len(dec.markers[1].points) == 30
            else:
                assert dec.markers[0].action == 3
            assert dec.markers[0].header.stamp.sec * 10**9 + dec.markers[0].header.stamp.nanosec == p["stamp_ns"]
            n += 1
        assert n == len(want)


def test_with_input_holds_both_and_list_finds_topics(tmp_path):
    folder = FIXTURES[1]
    bag = tmp_path / "in.mcap"
    _, n = write_bag(folder, bag)
    r = track(bag, "--list")
    assert "/camera/camera/depth/image_rect_raw" in r.stdout and "16UC1" in r.stdout
    assert "intensity      /camera/camera/infra1/image_rect_raw" in r.stdout
    out = tmp_path / "both.mcap"
    track(bag, "--out", out, "--with-input", "--quiet", "--background", folder / "background.png")
    with open(out, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        counts = {}
        for _s, ch, m in reader.iter_messages():
            counts[ch.topic] = counts.get(ch.topic, 0) + 1
    with open(out, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _s, ch, m, dec in reader.iter_decoded_messages(topics=["/camera/camera/depth/image_rect_raw"]):
            assert dec.encoding == "16UC1" and dec.header.frame_id == "camera_depth_optical_frame"
    assert counts["/camera/camera/depth/image_rect_raw"] == n
    assert counts["/camera/camera/depth/camera_info"] == n
    assert counts["/geoskel/pose"] == n and counts["/geoskel/markers"] == n


def test_json_summary_and_background_frames(tmp_path):
    bag = tmp_path / "in.mcap"
    write_bag(FIXTURES[0], bag)
    r = track(bag, "--json", "--quiet", "--background-frames", "5")
    s = json.loads(r.stdout)
    assert s["input"] == "mcap" and s["frames"] > 0 and "peak_rss_kb" in s
    assert s["depth_topic"] == "/camera/camera/depth/image_rect_raw"


def bad(args, code, *needles):
    r = track(*args, check=False)
    assert r.returncode == code, (r.returncode, r.stdout, r.stderr)
    assert "panicked" not in r.stderr
    for n in needles:
        assert n in r.stderr, (n, r.stderr)
    return r


def test_bad_inputs(tmp_path):
    folder = FIXTURES[0]
    good = tmp_path / "good.mcap"
    write_bag(folder, good)
    # Missing file.
    bad([tmp_path / "nope.mcap"], 1, "nope.mcap", "expected a recording folder or an .mcap file")
    # Not an MCAP.
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"hello, this is not a bag" * 10)
    bad([junk], 1, "expected an MCAP file")
    empty_file = tmp_path / "zero.mcap"
    empty_file.write_bytes(b"")
    bad([empty_file], 1, "an empty file")
    # Truncated: the frames before are tracked and written, exit code 3.
    data = good.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) * 2 // 3])
    out = tmp_path / "cut.jsonl"
    r = bad([cut, "--out", out], 3, "ends early")
    got = lines(out)
    assert 0 < len(got)
    # No depth topic.
    nodepth = tmp_path / "nodepth.mcap"
    write_bag(folder, nodepth, depth_encoding="mono8", with_intensity=False, frames_limit=3)
    bad([nodepth], 1, "expected a depth topic", "16UC1")
    # An unknown encoding on a named depth topic.
    bad([nodepth, "--depth-topic", "/camera/camera/depth/image_rect_raw"], 1, "expected depth encoded 16UC1", "mono8")
    # Depth and intensity of different sizes.
    r = bad([good, "--intensity-topic", "/camera/camera/depth/camera_info"], 1, "expected messages of type sensor_msgs/msg/Image")
    # No camera info.
    noinfo = tmp_path / "noinfo.mcap"
    write_bag(folder, noinfo, with_info=False, frames_limit=3)
    bad([noinfo], 1, "expected a sensor_msgs/msg/CameraInfo topic", "--camera")
    # ... fine with --camera.
    track(noinfo, "--camera", folder / "camera.json", "--quiet")
    # An empty recording (schemas, no messages).
    empty = tmp_path / "empty.mcap"
    write_bag(folder, empty, frames_limit=0)
    bad([empty], 1, "without messages")
    # NaN depth (32FC1 with NaN): read as no measurement, tracked without error.
    nan = tmp_path / "nan.mcap"
    write_bag(folder, nan, depth_encoding="32FC1", nan_every=2)
    r = track(nan, "--json", "--quiet", "--background", folder / "background.png")
    assert json.loads(r.stdout)["frames"] > 0
    # A wrong output extension.
    bad([good, "--out", tmp_path / "x.txt"], 1, "expected an output file ending in .jsonl or .mcap")


def test_different_sizes_refused(tmp_path):
    import numpy as np
    from mcap_ros2.writer import Writer
    from ros2_bag import CAMERA_INFO, IMAGE, image_msg

    bag = tmp_path / "sizes.mcap"
    with open(bag, "wb") as f:
        w = Writer(f)
        img = w.register_msgdef("sensor_msgs/msg/Image", IMAGE)
        for i in range(3):
            t = i * 33_333_333
            w.write_message("/d/depth/image_raw", img, image_msg(t, "d", np.full((20, 30), 1000, np.uint16), "16UC1"), log_time=t)
            w.write_message("/d/ir/image_raw", img, image_msg(t, "d", np.zeros((10, 15), np.uint16), "mono16"), log_time=t)
        w.finish()
    cam = tmp_path / "cam.json"
    cam.write_text(json.dumps({"width": 30, "height": 20, "fx": 30.0, "fy": 30.0, "cx": 15, "cy": 10}))
    bad([bag, "--camera", cam, "--intensity-topic", "/d/ir/image_raw"], 1, "expected intensity of the depth's size 30x20", "15x10")


def test_intensity_paired_by_nearest_stamp_within_half_a_period(tmp_path):
    folder = FIXTURES[1]  # 30 fps: half a period is 16.7 ms
    want = folder_poses(folder, tmp_path)
    bg = folder / "background.png"
    # 10 ms late (logged after its depth image): still paired, the same poses.
    late = tmp_path / "late.mcap"
    write_bag(folder, late, intensity_offset_ns=10_000_000)
    out = tmp_path / "late.jsonl"
    track(late, "--out", out, "--no-timings", "--quiet", "--background", bg)
    assert lines(out) == want
    # 10 ms early: the same.
    early = tmp_path / "early.mcap"
    write_bag(folder, early, intensity_offset_ns=-10_000_000)
    out = tmp_path / "early.jsonl"
    track(early, "--out", out, "--no-timings", "--quiet", "--background", bg)
    assert lines(out) == want
    s = json.loads(track(early, "--json", "--quiet", "--background", bg).stdout)
    assert s["intensity_frames"] == s["frames"] == len(want)
    # Intensity for every third frame only: the others, 33 ms from the nearest
    # intensity image (over half a period), go without.
    sparse = tmp_path / "sparse.mcap"
    write_bag(folder, sparse, intensity_every=3)
    s = json.loads(track(sparse, "--json", "--quiet", "--background", bg).stdout)
    assert s["intensity_frames"] == (len(want) + 2) // 3, s


def test_distortion_models(tmp_path):
    folder = FIXTURES[0]
    bg = folder / "background.png"
    for model, d in [
        ("plumb_bob", [0.05, -0.01, 0.0, 0.0, 0.0]),
        ("rational_polynomial", [0.05, -0.01, 0.001, 0.0, 0.0, 0.01, 0.0, 0.0]),
        ("equidistant", [0.01, 0.0, 0.0, 0.0]),
    ]:
        bag = tmp_path / f"{model}.mcap"
        write_bag(folder, bag, distortion=(model, d), frames_limit=15)
        assert "(distortion undone)" in track(bag, "--list").stdout
        s = json.loads(track(bag, "--json", "--quiet", "--background", bg).stdout)
        assert s["frames"] == 15
    odd = tmp_path / "odd.mcap"
    write_bag(folder, odd, distortion=("fisheye_kb8", [0.1, 0, 0, 0]), frames_limit=3)
    bad([odd], 1, "expected the distortion model plumb_bob, rational_polynomial or equidistant", "fisheye_kb8")


def _long_bag(tmp_path, repeat=100):
    """The ToF fixture looped (``convert --repeat``): long enough to stop midway
    (about 5 s of tracking on this machine)."""
    convert = Path(TRACK).with_name("convert")
    bag = tmp_path / "long.mcap"
    subprocess.run([convert, FIXTURES[0], bag, "--repeat", str(repeat)], check=True,
                   capture_output=True, timeout=600)
    return bag


def _stop_midway(args, sig, ready, timeout_s=60.0):
    """Runs ``track`` and sends it `sig` as soon as ``ready()`` says its output holds
    something (not after a fixed time: a faster build would finish first)."""
    import time
    p = subprocess.Popen([TRACK, *map(str, args)], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    start = time.monotonic()
    while p.poll() is None and not ready() and time.monotonic() - start < timeout_s:
        time.sleep(0.02)
    assert p.poll() is None, "track finished before it could be stopped midway"
    p.send_signal(sig)
    out, err = p.communicate(timeout=120)
    return p.returncode, out, err


def _has_line(path):
    return lambda: path.exists() and b"\n" in path.read_bytes()


def _has_chunk(path):
    return lambda: path.exists() and len(_stream_poses(path)[0]) > 0


def _stream_poses(path):
    """Every pose message the official streaming reader can read, and how it ended."""
    from mcap.records import Channel, Message
    from mcap.stream_reader import StreamReader
    topics, poses, end = {}, [], None
    with open(path, "rb") as f:
        try:
            for rec in StreamReader(f, skip_magic=False).records:
                if isinstance(rec, Channel):
                    topics[rec.id] = rec.topic
                elif isinstance(rec, Message) and topics.get(rec.channel_id) == "/geoskel/pose":
                    poses.append(json.loads(rec.data))
        except Exception as e:  # the unfinished chunk of a killed writer
            end = e
    return poses, end


def test_interrupted_outputs_are_complete_up_to_where_they_stop(tmp_path):
    import signal
    bag = _long_bag(tmp_path)
    bg = ["--background-topic", "/camera/camera/depth/background"]
    # Ctrl-C: the loop stops after the frame in hand, both outputs are finished.
    jl = tmp_path / "int.jsonl"
    code, out, err = _stop_midway([bag, *bg, "--out", jl, "--json"], signal.SIGINT, _has_line(jl))
    assert code == 130, err
    summary = json.loads(out)
    assert summary["interrupted"] is True
    got = lines(jl)
    assert 0 < len(got) == summary["frames"] < 5000  # of the 100 × 50 frames
    assert [p["frame"] for p in got] == list(range(len(got)))
    mc = tmp_path / "int.mcap"
    code, out, err = _stop_midway([bag, *bg, "--out", mc, "--json"], signal.SIGINT, _has_chunk(mc))
    assert code == 130, err
    n = json.loads(out)["frames"]
    with open(mc, "rb") as f:
        reader = make_reader(f)
        stats = reader.get_summary().statistics
        assert stats.message_count == 2 * n  # a pose and a marker array a frame
        poses = [json.loads(m.data) for _, c, m in reader.iter_messages(topics=["/geoskel/pose"])]
    assert [p["frame"] for p in poses] == list(range(n))
    # Killed outright: the JSON Lines end at the end of a line; the MCAP file reads
    # (with the official streaming reader) up to its last finished chunk, at most a
    # second behind.
    jl = tmp_path / "kill.jsonl"
    code, _, _ = _stop_midway([bag, *bg, "--out", jl, "--quiet"], signal.SIGKILL, _has_line(jl))
    assert code == -signal.SIGKILL
    text = jl.read_text()
    assert text.endswith("\n")
    got = [json.loads(l) for l in text.splitlines()]
    assert len(got) > 0 and [p["frame"] for p in got] == list(range(len(got)))
    mc = tmp_path / "kill.mcap"
    code, _, _ = _stop_midway([bag, *bg, "--out", mc, "--quiet"], signal.SIGKILL, _has_chunk(mc))
    assert code == -signal.SIGKILL
    poses, end = _stream_poses(mc)
    assert len(poses) > 0, end
    assert [p["frame"] for p in poses] == list(range(len(poses)))
