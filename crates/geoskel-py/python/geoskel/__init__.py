"""geoskel: full-body skeleton tracking of one person from a depth camera.

    >>> import geoskel
    >>> scene = geoskel.SyntheticScene("tof", "average", "wave")
    >>> tracker = geoskel.Tracker(scene.camera, background=scene.background())
    >>> for i in range(scene.default_frames):
    ...     frame = scene.render(i)
    ...     pose = tracker.track(frame.depth, frame.intensity)
    >>> pose.state
    'tracking'

Depth comes as (H, W) numpy arrays: uint16 in the camera's depth units (millimetres
for most cameras; not copied when C-contiguous) or float32 in metres. A
:class:`Pose` gives the state, the 16 joints as a (16, 3) float32 array in metres in
the camera frame (x right, y down, z forward), the landmarks, the joint angles and
the per-stage timings. Recordings (folders of FORMATS.md, ROS 2 MCAP files) open with
:func:`open_recording` and iterate as :class:`Frame` objects; :class:`PoseWriter`
writes JSON Lines or MCAP.
"""

from ._geoskel import (
    JOINT_NAMES,
    LANDMARK_NAMES,
    Camera,
    Frame,
    Pose,
    PoseWriter,
    Recording,
    RecordingIter,
    SyntheticScene,
    Tracker,
    __version__,
    open_recording,
)
from .errors import (
    ConfigError,
    DtypeError,
    FormatError,
    GeoskelError,
    ModelError,
    ShapeError,
    TruncatedError,
)

__all__ = [
    "JOINT_NAMES",
    "LANDMARK_NAMES",
    "Camera",
    "ConfigError",
    "DtypeError",
    "FormatError",
    "Frame",
    "GeoskelError",
    "ModelError",
    "Pose",
    "PoseWriter",
    "Recording",
    "RecordingIter",
    "ShapeError",
    "SyntheticScene",
    "Tracker",
    "TruncatedError",
    "__version__",
    "open_recording",
]
