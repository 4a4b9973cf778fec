"""Type stubs of the compiled module geoskel._geoskel (checked with mypy.stubtest)."""

import os
from types import TracebackType
from typing import Any, Dict, Mapping, Optional, Tuple, Union, final

import numpy as np
import numpy.typing as npt

JOINT_NAMES: Tuple[str, ...]
LANDMARK_NAMES: Tuple[str, ...]
__version__: str
__all__ = [
    "Camera",
    "Frame",
    "JOINT_NAMES",
    "LANDMARK_NAMES",
    "Pose",
    "PoseWriter",
    "Recording",
    "RecordingIter",
    "SyntheticScene",
    "Tracker",
    "__version__",
    "open_recording",
]

_Path = Union[str, "os.PathLike[str]"]

@final
class Camera:
    """Pinhole intrinsics of a depth camera (FORMATS.md camera.json)."""

    def __new__(
        cls,
        width: int,
        height: int,
        fx: float,
        fy: float,
        cx: float,
        cy: float,
        *,
        depth_unit_m: float = 0.001,
        fps: float = 30.0,
    ) -> "Camera": ...
    @staticmethod
    def from_json(path: _Path) -> "Camera": ...
    @property
    def width(self) -> int: ...
    @property
    def height(self) -> int: ...
    @property
    def fx(self) -> float: ...
    @property
    def fy(self) -> float: ...
    @property
    def cx(self) -> float: ...
    @property
    def cy(self) -> float: ...
    @property
    def depth_unit_m(self) -> float: ...
    @property
    def fps(self) -> float: ...
    @property
    def shape(self) -> Tuple[int, int]: ...
    def to_dict(self) -> Dict[str, Any]: ...
    def __eq__(self, other: object, /) -> bool: ...

@final
class Pose:
    """One frame's result."""

    @property
    def frame(self) -> int: ...
    @property
    def stamp_ns(self) -> int: ...
    @property
    def state(self) -> str: ...
    @property
    def tracking(self) -> bool: ...
    @property
    def joints(self) -> Optional[npt.NDArray[np.float32]]: ...
    @property
    def joint_names(self) -> Tuple[str, ...]: ...
    @property
    def landmarks(self) -> Dict[str, Optional[npt.NDArray[np.float32]]]: ...
    @property
    def landmark_array(self) -> npt.NDArray[np.float32]: ...
    @property
    def joint_angles(self) -> npt.NDArray[np.float32]: ...
    @property
    def timings(self) -> Dict[str, int]: ...
    @property
    def fit_rms_m(self) -> float: ...
    @property
    def foreground_pixels(self) -> int: ...
    def to_json(self, *, timings: bool = True) -> str: ...

@final
class Tracker:
    """The tracker: one person, frame by frame; every buffer sized at construction."""

    def __new__(
        cls,
        camera: Camera,
        *,
        background: Optional[npt.NDArray[Any]] = None,
        skeleton: Optional[Union[str, "os.PathLike[str]"]] = None,
        config: Optional[Union[Mapping[str, Any], str]] = None,
        sensor: str = "structured-light",
    ) -> "Tracker": ...
    def track(
        self,
        depth: npt.NDArray[Any],
        intensity: Optional[npt.NDArray[Any]] = None,
        *,
        stamp_ns: Optional[int] = None,
    ) -> Pose: ...
    @property
    def state(self) -> str: ...
    @property
    def camera(self) -> Camera: ...
    @property
    def frames(self) -> int: ...
    @property
    def last_input_copied(self) -> bool: ...
    @property
    def measures(self) -> Optional[Dict[str, float]]: ...
    def reset(self) -> None: ...

@final
class Frame:
    """One frame of a recording."""

    @property
    def index(self) -> int: ...
    @property
    def stamp_ns(self) -> int: ...
    @property
    def depth(self) -> npt.NDArray[np.uint16]: ...
    @property
    def intensity(self) -> Optional[npt.NDArray[Any]]: ...
    @property
    def ground_truth(self) -> Optional[npt.NDArray[np.float32]]: ...

@final
class Recording:
    """A recording folder or a ROS 2 MCAP file; iterate it for its frames."""

    @property
    def camera(self) -> Camera: ...
    @property
    def path(self) -> str: ...
    @property
    def background(self) -> Optional[npt.NDArray[np.uint16]]: ...
    @property
    def topics(self) -> Optional[Tuple[str, Optional[str], Optional[str]]]: ...
    def use_background_topic(self, topic: str) -> None: ...
    def __len__(self) -> int: ...
    def __iter__(self) -> "RecordingIter": ...

@final
class RecordingIter:
    """The frames of a recording, in order."""

    def __iter__(self) -> "RecordingIter": ...
    def __next__(self) -> Frame: ...

def open_recording(
    path: _Path,
    *,
    depth_topic: Optional[str] = None,
    intensity_topic: Optional[str] = None,
    camera_info_topic: Optional[str] = None,
    camera: Optional[Camera] = None,
) -> Recording: ...

@final
class SyntheticScene:
    """A synthetic person performing a scripted motion, rendered as a depth camera
    sees it."""

    def __new__(
        cls,
        profile: str = "tof",
        body: str = "average",
        motion: str = "wave",
        *,
        seed: int = 7,
    ) -> "SyntheticScene": ...
    @property
    def camera(self) -> Camera: ...
    @property
    def default_frames(self) -> int: ...
    def background(self) -> npt.NDArray[np.uint16]: ...
    def render(self, index: int) -> Frame: ...

@final
class PoseWriter:
    """Writes poses to .jsonl or .mcap; a context manager."""

    def __new__(cls, path: _Path, *, timings: bool = True, frame_id: str = "") -> "PoseWriter": ...
    def write(self, pose: Pose) -> None: ...
    def close(self) -> None: ...
    def __enter__(self) -> "PoseWriter": ...
    def __exit__(
        self,
        *_exc: Any,
    ) -> bool: ...
