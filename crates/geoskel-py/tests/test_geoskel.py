"""The Python package: shapes and dtypes, no-copy input, errors, the GIL, and the
same poses as the `track` binary (issue 7). TRACK names the binary."""

import json
import os
import subprocess
import threading
from pathlib import Path

import numpy as np
import pytest

import geoskel

ROOT = Path(__file__).resolve().parents[3]
FIXTURE = ROOT / "fixtures" / "tof_average_wave"
KINECT = ROOT / "fixtures" / "kinect_short_kick"
TRACK = os.environ.get("TRACK", str(ROOT / "target" / "release" / "track"))


def track_recording(path, sensor="structured-light", config=None, **kw):
    rec = geoskel.open_recording(path, **kw)
    t = geoskel.Tracker(rec.camera, background=rec.background, sensor=sensor, config=config)
    return [t.track(f.depth, f.intensity, stamp_ns=f.stamp_ns) for f in rec]


def test_pose_shapes_and_dtypes():
    poses = track_recording(FIXTURE)
    p = poses[-1]
    assert p.state == "tracking" and p.tracking
    assert p.joints.shape == (16, 3) and p.joints.dtype == np.float32
    assert np.isfinite(p.joints).all()
    assert p.joint_names == geoskel.JOINT_NAMES and len(p.joint_names) == 16
    assert set(p.landmarks) == set(geoskel.LANDMARK_NAMES)
    assert p.landmark_array.shape == (11, 3) and p.landmark_array.dtype == np.float32
    for name, v in p.landmarks.items():
        assert v is None or (v.shape == (3,) and v.dtype == np.float32)
    assert p.joint_angles.dtype == np.float32 and p.joint_angles.shape[0] > 30
    assert set(p.timings) == {"preprocess", "graph", "geodesic", "landmarks", "flow", "ik", "total"}
    first = poses[0]
    assert first.state == "calibrating" and first.joints is None and first.joint_angles.shape == (0,)
    # Frames and recordings.
    rec = geoskel.open_recording(FIXTURE)
    assert len(rec) == 50 and rec.camera.shape == (204, 204)
    f = next(iter(rec))
    assert f.depth.dtype == np.uint16 and f.depth.shape == (204, 204)
    assert f.intensity.dtype == np.uint16 and f.intensity.shape == (204, 204)  # ToF amplitude
    assert rec.background.shape == (204, 204)


def test_synthetic_scene_matches_its_ground_truth():
    scene = geoskel.SyntheticScene("tof", "average", "wave")
    t = geoskel.Tracker(scene.camera, background=scene.background())
    errs = []
    for i in range(scene.default_frames):
        f = scene.render(i)
        assert f.ground_truth.shape == (16, 3)
        p = t.track(f.depth, f.intensity, stamp_ns=f.stamp_ns)
        if p.tracking:
            errs.append(np.linalg.norm(p.joints - f.ground_truth, axis=1).mean())
    assert len(errs) > 0.9 * scene.default_frames
    assert np.mean(errs) < 0.05  # the ToF profile's 16-joint error, README: ~30 mm


def test_no_copy_for_contiguous_input_and_copies_otherwise():
    rec = geoskel.open_recording(KINECT)
    frames = list(rec)
    t = geoskel.Tracker(rec.camera, background=rec.background)
    f = frames[0]
    # The frame's arrays are numpy's own (one object, not a fresh copy per access).
    assert f.depth is f.depth and np.shares_memory(f.depth, f.depth)
    before = f.depth.copy()
    t.track(f.depth, f.intensity)
    assert not t.last_input_copied
    assert (f.depth == before).all()  # read, never written
    # Fortran order, a strided view, float32 metres: copied (or converted).
    t.track(np.asfortranarray(f.depth), f.intensity)
    assert t.last_input_copied
    big = np.zeros((480, 1280), np.uint16)
    big[:, ::2] = f.depth
    view = big[:, ::2]
    assert not view.flags["C_CONTIGUOUS"]
    t.track(view, f.intensity)
    assert t.last_input_copied
    t.track(f.depth.astype(np.float32) / 1000.0, f.intensity)
    assert t.last_input_copied


def test_float_metres_give_the_same_poses_as_millimetres():
    rec = geoskel.open_recording(FIXTURE)
    a = geoskel.Tracker(rec.camera, background=rec.background)
    b = geoskel.Tracker(rec.camera, background=rec.background.astype(np.float32) / 1000.0)
    for f in rec:
        pa = a.track(f.depth, f.intensity, stamp_ns=f.stamp_ns)
        m = f.depth.astype(np.float32) / np.float32(1000.0)
        pb = b.track(m, f.intensity, stamp_ns=f.stamp_ns)
        assert pa.to_json(timings=False) == pb.to_json(timings=False)


def test_same_poses_as_the_track_binary(tmp_path):
    for folder in [FIXTURE, KINECT]:
        out = tmp_path / f"{folder.name}.jsonl"
        subprocess.run([TRACK, folder, "--out", out, "--no-timings", "-q"], check=True)
        want = out.read_text().splitlines()
        got = [p.to_json(timings=False) for p in track_recording(folder)]
        assert got == want
        # And through PoseWriter, byte for byte.
        mine = tmp_path / f"{folder.name}-py.jsonl"
        with geoskel.PoseWriter(mine, timings=False) as w:
            for p in track_recording(folder):
                w.write(p)
        assert mine.read_bytes() == out.read_bytes()


def test_sensor_settings_as_the_track_binary(tmp_path):
    # The time-of-flight settings: the same poses as `track --sensor tof`, and the
    # same as its one field set by hand; config fields go over the sensor's.
    out = tmp_path / "tof.jsonl"
    subprocess.run([TRACK, FIXTURE, "--sensor", "tof", "--out", out, "--no-timings", "-q"], check=True)
    want = out.read_text().splitlines()
    got = [p.to_json(timings=False) for p in track_recording(FIXTURE, sensor="tof")]
    assert got == want
    by_hand = track_recording(FIXTURE, config={"preprocess": {"flying_pixel_jump_m": 0.06}})
    assert [p.to_json(timings=False) for p in by_hand] == want
    plain = [p.to_json(timings=False) for p in track_recording(FIXTURE)]
    assert plain != want, "the flying-pixel filter changed nothing on a ToF recording"
    off = track_recording(FIXTURE, sensor="tof", config={"preprocess": {"flying_pixel_jump_m": 0.0}})
    assert [p.to_json(timings=False) for p in off] == plain
    cam = geoskel.Camera(204, 204, 280.0, 280.0, 101.5, 101.5, fps=10)
    with pytest.raises(geoskel.ConfigError, match="structured-light, tof"):
        geoskel.Tracker(cam, sensor="sonar")


def test_mcap_recordings_and_mcap_output(tmp_path):
    bag = tmp_path / "wave.mcap"
    subprocess.run([str(Path(TRACK).with_name("convert")), FIXTURE, bag], check=True, capture_output=True)
    rec = geoskel.open_recording(bag)
    assert rec.topics[0] == "/camera/camera/depth/image_rect_raw"
    with pytest.raises(TypeError, match="streamed"):
        len(rec)
    rec.use_background_topic("/camera/camera/depth/background")
    t = geoskel.Tracker(rec.camera, background=rec.background)
    got = [t.track(f.depth, f.intensity, stamp_ns=f.stamp_ns).to_json(timings=False) for f in rec]
    want = [p.to_json(timings=False) for p in track_recording(FIXTURE)]
    assert got == want
    out = tmp_path / "poses.mcap"
    with geoskel.PoseWriter(out, frame_id="cam") as w:
        for p in track_recording(FIXTURE):
            w.write(p)
    assert out.stat().st_size > 1000 and out.read_bytes()[:8] == b"\x89MCAP0\r\n"


def test_typed_errors_name_expected_and_actual(tmp_path):
    cam = geoskel.Camera(204, 204, 280.0, 280.0, 101.5, 101.5, fps=10)
    t = geoskel.Tracker(cam)
    with pytest.raises(geoskel.ShapeError, match=r"expected an array of shape \(204, 204\).*got uint16 of shape \(10, 20\)"):
        t.track(np.zeros((10, 20), np.uint16))
    with pytest.raises(ValueError):  # ShapeError is a ValueError too
        t.track(np.zeros((204,), np.uint16))
    with pytest.raises(geoskel.DtypeError, match=r"expected uint16 .* or float32 .*got float64"):
        t.track(np.zeros((204, 204), np.float64))
    with pytest.raises(TypeError):
        t.track(np.zeros((204, 204), np.int32))
    with pytest.raises(geoskel.DtypeError, match="intensity"):
        t.track(np.zeros((204, 204), np.uint16), np.zeros((204, 204), np.float32))
    with pytest.raises(geoskel.ShapeError, match=r"intensity.*\(204, 204, 3\)"):
        t.track(np.zeros((204, 204), np.uint16), np.zeros((204, 204, 4), np.uint8))
    with pytest.raises(geoskel.ConfigError, match="fx"):
        geoskel.Camera(204, 204, 0.0, 280.0, 101.5, 101.5)
    with pytest.raises(geoskel.ConfigError):
        geoskel.Tracker(cam, config={"graph": {"delta_m": -1.0}})
    with pytest.raises(geoskel.ConfigError):
        geoskel.Tracker(cam, config="{not json")
    with pytest.raises(FileNotFoundError):
        geoskel.open_recording(tmp_path / "missing")
    with pytest.raises(FileNotFoundError):
        geoskel.Tracker(cam, skeleton=tmp_path / "missing.urdf")
    with pytest.raises(FileNotFoundError):
        geoskel.Camera.from_json(tmp_path / "camera.json")
    with pytest.raises(geoskel.ModelError, match="pelvis"):
        geoskel.Tracker(cam, skeleton='<robot name="x"><link name="base"/></robot>')
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not an mcap file at all")
    with pytest.raises(geoskel.FormatError, match="expected an MCAP file"):
        geoskel.open_recording(junk)
    bad_png = tmp_path / "rec"
    (bad_png / "depth").mkdir(parents=True)
    (bad_png / "camera.json").write_text(json.dumps(cam.to_dict()))
    (bad_png / "depth" / "000000.png").write_bytes(b"garbage")
    rec = geoskel.open_recording(bad_png)
    with pytest.raises(geoskel.FormatError, match="000000.png"):
        next(iter(rec))
    with pytest.raises(geoskel.ConfigError, match="motion"):
        geoskel.SyntheticScene("tof", "average", "moonwalk")
    with pytest.raises(geoskel.ConfigError, match=".jsonl or .mcap"):
        geoskel.PoseWriter(tmp_path / "x.csv")
    # NaN and infinite metres are no measurement, not an error.
    d = np.full((204, 204), np.nan, np.float32)
    d[0, 0] = np.inf
    assert t.track(d).state == "calibrating"


def test_the_gil_is_released_while_tracking():
    rec = geoskel.open_recording(KINECT)
    f = next(iter(rec))
    t = geoskel.Tracker(rec.camera)  # no background: the slow, calibrating case
    t.track(f.depth, f.intensity)
    count = [0]
    stop = threading.Event()

    def spin():
        while not stop.is_set():
            count[0] += 1

    th = threading.Thread(target=spin)
    th.start()
    try:
        during = []
        for _ in range(3):
            c0 = count[0]
            t.track(f.depth, f.intensity)
            during.append(count[0] - c0)
    finally:
        stop.set()
        th.join()
    # With the GIL held for a whole call the other thread would not run at all.
    assert min(during) > 0, during


def test_reset_and_determinism():
    rec = geoskel.open_recording(FIXTURE)
    frames = list(rec)
    t = geoskel.Tracker(rec.camera, background=rec.background)
    def run():
        out = []
        for f in frames:
            d = json.loads(t.track(f.depth, f.intensity, stamp_ns=f.stamp_ns).to_json(timings=False))
            d.pop("frame")  # the input's index keeps counting
            out.append(d)
        return out

    a = run()
    t.reset()
    assert t.state == "calibrating" and t.frames == 0
    assert run() == a
