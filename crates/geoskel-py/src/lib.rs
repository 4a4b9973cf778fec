//! `geoskel._geoskel`: the Python face of geoskel-core (pyo3 0.30, numpy 0.30,
//! abi3 for Python 3.9 and later). The pure-Python package `geoskel` re-exports it;
//! the stub `_geoskel.pyi` documents every name.

use geoskel_core::io::{
    Frame as CoreFrame, IntensityBuf, McapFrames, McapRecording, PoseMcapWriter, PoseStreamOptions,
    Recording as FolderRecording, TopicSelect,
};
use geoskel_core::{Intensity, Intrinsics, TrackState, TrackerConfig};
use numpy::ndarray::Array2;
use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyArrayMethods, PyUntypedArray, PyUntypedArrayMethods,
};
use pyo3::exceptions::{PyFileNotFoundError, PyOSError, PyStopIteration, PyTypeError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyDict, PyTuple};
use std::path::PathBuf;

// ---------------------------------------------------------------- errors

/// The exception classes of `geoskel.errors` (defined in Python, so that they can
/// derive from both `GeoskelError` and the builtin they refine).
fn exc<'py>(py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyAny>> {
    static MODULE: PyOnceLock<Py<PyModule>> = PyOnceLock::new();
    let m = MODULE.get_or_try_init(py, || py.import("geoskel.errors").map(Bound::unbind))?;
    m.bind(py).getattr(name)
}

fn raise(py: Python<'_>, class: &str, msg: String) -> PyErr {
    match exc(py, class) {
        Ok(c) => match c.call1((msg.clone(),)) {
            Ok(inst) => PyErr::from_value(inst),
            Err(e) => e,
        },
        Err(e) => e,
    }
}

/// A core error as the matching Python exception.
fn to_py(py: Python<'_>, e: geoskel_core::Error) -> PyErr {
    use geoskel_core::Error as E;
    let msg = e.to_string();
    match &e {
        E::Io { source, .. } if source.kind() == std::io::ErrorKind::NotFound => {
            PyFileNotFoundError::new_err(msg)
        }
        E::Missing { .. } => PyFileNotFoundError::new_err(msg),
        E::Io { .. } => PyOSError::new_err(msg),
        E::FrameSize { .. } | E::BufferLength { .. } => raise(py, "ShapeError", msg),
        E::PixelFormat { .. } => raise(py, "DtypeError", msg),
        E::Intrinsics { .. } | E::Config { .. } => raise(py, "ConfigError", msg),
        E::Urdf { .. }
        | E::UrdfMissingJoint { .. }
        | E::UrdfCycle { .. }
        | E::UrdfJointType { .. } => raise(py, "ModelError", msg),
        E::Truncated { .. } => raise(py, "TruncatedError", msg),
        _ => raise(py, "FormatError", msg),
    }
}

trait OrPy<T> {
    fn py(self, py: Python<'_>) -> PyResult<T>;
}
impl<T> OrPy<T> for geoskel_core::Result<T> {
    fn py(self, py: Python<'_>) -> PyResult<T> {
        self.map_err(|e| to_py(py, e))
    }
}

// ---------------------------------------------------------------- camera

/// Pinhole intrinsics of a depth camera (FORMATS.md `camera.json`).
#[pyclass(module = "geoskel._geoskel", frozen, from_py_object)]
#[derive(Clone, Copy)]
struct Camera {
    inner: Intrinsics,
}

#[pymethods]
impl Camera {
    #[new]
    #[pyo3(signature = (width, height, fx, fy, cx, cy, *, depth_unit_m = 0.001, fps = 30.0))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        width: u32,
        height: u32,
        fx: f64,
        fy: f64,
        cx: f64,
        cy: f64,
        depth_unit_m: f64,
        fps: f64,
    ) -> PyResult<Self> {
        let inner = Intrinsics {
            width,
            height,
            fx,
            fy,
            cx,
            cy,
            depth_unit_m,
            fps,
        };
        inner.validate().py(py)?;
        Ok(Camera { inner })
    }

    /// Reads a `camera.json`.
    #[staticmethod]
    fn from_json(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        let text = std::fs::read_to_string(&path)
            .map_err(|e| to_py(py, geoskel_core::Error::io(&path, e)))?;
        let inner: Intrinsics = serde_json::from_str(&text)
            .map_err(|e| raise(py, "FormatError", format!("{}: {e}", path.display())))?;
        inner.validate().py(py)?;
        Ok(Camera { inner })
    }

    #[getter]
    fn width(&self) -> u32 {
        self.inner.width
    }
    #[getter]
    fn height(&self) -> u32 {
        self.inner.height
    }
    #[getter]
    fn fx(&self) -> f64 {
        self.inner.fx
    }
    #[getter]
    fn fy(&self) -> f64 {
        self.inner.fy
    }
    #[getter]
    fn cx(&self) -> f64 {
        self.inner.cx
    }
    #[getter]
    fn cy(&self) -> f64 {
        self.inner.cy
    }
    #[getter]
    fn depth_unit_m(&self) -> f64 {
        self.inner.depth_unit_m
    }
    #[getter]
    fn fps(&self) -> f64 {
        self.inner.fps
    }
    /// `(height, width)`, the shape depth arrays must have.
    #[getter]
    fn shape(&self) -> (usize, usize) {
        (self.inner.height as usize, self.inner.width as usize)
    }

    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        let c = &self.inner;
        d.set_item("width", c.width)?;
        d.set_item("height", c.height)?;
        d.set_item("fx", c.fx)?;
        d.set_item("fy", c.fy)?;
        d.set_item("cx", c.cx)?;
        d.set_item("cy", c.cy)?;
        d.set_item("depth_unit_m", c.depth_unit_m)?;
        d.set_item("fps", c.fps)?;
        Ok(d)
    }

    fn __repr__(&self) -> String {
        let c = &self.inner;
        format!(
            "Camera(width={}, height={}, fx={}, fy={}, cx={}, cy={}, depth_unit_m={}, fps={})",
            c.width, c.height, c.fx, c.fy, c.cx, c.cy, c.depth_unit_m, c.fps
        )
    }

    fn __eq__(&self, other: &Camera) -> bool {
        self.inner == other.inner
    }
}

// ---------------------------------------------------------------- pose

/// One frame's result.
#[pyclass(module = "geoskel._geoskel", frozen)]
struct Pose {
    inner: geoskel_core::Pose,
}

fn points<'py>(py: Python<'py>, p: &[[f32; 3]]) -> Bound<'py, PyArray2<f32>> {
    Array2::from_shape_fn((p.len(), 3), |(i, c)| p[i][c]).into_pyarray(py)
}

#[pymethods]
impl Pose {
    /// 0-based index of the input frame.
    #[getter]
    fn frame(&self) -> u64 {
        self.inner.frame
    }
    /// The input's time stamp, nanoseconds.
    #[getter]
    fn stamp_ns(&self) -> i64 {
        self.inner.stamp_ns
    }
    /// `"calibrating"`, `"tracking"` or `"lost"`.
    #[getter]
    fn state(&self) -> &'static str {
        self.inner.state.as_str()
    }
    /// Whether the skeleton was fitted this frame.
    #[getter]
    fn tracking(&self) -> bool {
        self.inner.state == TrackState::Tracking && self.inner.joints.is_some()
    }
    /// The 16 joints, a (16, 3) float32 array in metres (camera frame), or `None`
    /// while not tracking.
    #[getter]
    fn joints<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray2<f32>>> {
        self.inner.joints.map(|j| points(py, &j))
    }
    /// The joints' names, in the order of `joints`' rows.
    #[getter]
    fn joint_names<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        PyTuple::new(py, geoskel_core::JOINT_NAMES)
    }
    /// The eleven landmarks, name to a (3,) float32 array or `None` where not found.
    #[getter]
    fn landmarks<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (name, p) in geoskel_core::LANDMARK_NAMES
            .iter()
            .zip(&self.inner.landmarks)
        {
            match p {
                Some(p) => d.set_item(*name, p.to_vec().into_pyarray(py))?,
                None => d.set_item(*name, py.None())?,
            }
        }
        Ok(d)
    }
    /// The landmarks as an (11, 3) float32 array, NaN where not found (rows in the
    /// order of `LANDMARK_NAMES`).
    #[getter]
    fn landmark_array<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f32>> {
        let p: Vec<[f32; 3]> = self
            .inner
            .landmarks
            .iter()
            .map(|p| p.unwrap_or([f32::NAN; 3]))
            .collect();
        points(py, &p)
    }
    /// The fitted pose vector q (the body model's degrees of freedom, radians and,
    /// for the root's first three, metres), empty while not tracking.
    #[getter]
    fn joint_angles<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f32>> {
        let n = if self.inner.joints.is_some() {
            self.inner.dofs
        } else {
            0
        };
        self.inner.joint_angles[..n].to_vec().into_pyarray(py)
    }
    /// Wall time of each stage, microseconds.
    #[getter]
    fn timings<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let t = &self.inner.timings;
        let d = PyDict::new(py);
        for (k, v) in t.stages() {
            d.set_item(k, v)?;
        }
        Ok(d)
    }
    /// Root-mean-square distance of the fit's targets from their joints, metres.
    #[getter]
    fn fit_rms_m(&self) -> f32 {
        self.inner.fit_rms_m
    }
    /// Number of foreground pixels.
    #[getter]
    fn foreground_pixels(&self) -> u32 {
        self.inner.foreground_pixels
    }
    /// The pose as one line of the JSON Lines stream (FORMATS.md), without the newline.
    #[pyo3(signature = (*, timings = true))]
    fn to_json(&self, timings: bool) -> String {
        let mut s = String::new();
        geoskel_core::io::write_pose_line(&mut s, &self.inner, PoseStreamOptions { timings });
        s.trim_end().to_string()
    }
    fn __repr__(&self) -> String {
        format!(
            "Pose(frame={}, state={:?}, joints={})",
            self.inner.frame,
            self.inner.state.as_str(),
            if self.inner.joints.is_some() {
                "(16, 3)"
            } else {
                "None"
            }
        )
    }
}

// ---------------------------------------------------------------- tracker

/// The tracker: one person, frame by frame; every buffer sized at construction.
#[pyclass(module = "geoskel._geoskel")]
struct Tracker {
    inner: geoskel_core::Tracker,
    camera: Intrinsics,
    depth_buf: Vec<u16>,
    gray8_buf: Vec<u8>,
    gray16_buf: Vec<u16>,
    rgb_buf: Vec<u8>,
    frames: u64,
    copied: bool,
}

fn shape_of(a: &Bound<'_, PyUntypedArray>) -> String {
    let s: Vec<String> = a.shape().iter().map(|d| d.to_string()).collect();
    if s.len() == 1 {
        format!("({},)", s[0])
    } else {
        format!("({})", s.join(", "))
    }
}

fn dtype_name(a: &Bound<'_, PyUntypedArray>) -> String {
    a.dtype()
        .str()
        .map(|s| s.to_string())
        .unwrap_or_else(|_| "?".into())
}

/// `depth` as `(H, W)` in the camera's size, else ShapeError.
fn check_shape(
    py: Python<'_>,
    what: &str,
    a: &Bound<'_, PyUntypedArray>,
    cam: &Intrinsics,
    channels: Option<usize>,
) -> PyResult<()> {
    let (h, w) = (cam.height as usize, cam.width as usize);
    let ok = match channels {
        None => a.shape() == [h, w],
        Some(c) => a.shape() == [h, w, c],
    };
    if !ok {
        let want = match channels {
            None => format!("({h}, {w})"),
            Some(c) => format!("({h}, {w}, {c})"),
        };
        return Err(raise(
            py,
            "ShapeError",
            format!(
                "{what}: expected an array of shape {want} (the camera's height and width), got {} of shape {}",
                dtype_name(a),
                shape_of(a)
            ),
        ));
    }
    Ok(())
}

/// A 2-D or 3-D array's elements in C order: borrowed when contiguous, else copied
/// into `buf`. Returns the slice and whether it was copied.
fn elements<'a, T: numpy::Element + Copy>(
    a: &'a Bound<'_, numpy::PyArrayDyn<T>>,
    ro: &'a numpy::PyReadonlyArrayDyn<'_, T>,
    buf: &'a mut Vec<T>,
) -> (&'a [T], bool) {
    let _ = a;
    // (`as_slice` accepts Fortran order too, whose elements would come transposed.)
    match ro.as_slice() {
        Ok(s) if ro.is_c_contiguous() => (s, false),
        _ => {
            buf.clear();
            buf.extend(ro.as_array().iter().copied());
            (buf.as_slice(), true)
        }
    }
}

#[pymethods]
impl Tracker {
    /// `Tracker(camera, *, background=None, skeleton=None, config=None,
    /// sensor="structured-light")`.
    ///
    /// background: the empty scene's depth, (H, W) uint16 in depth units or float32
    /// in metres. skeleton: a URDF file (path) or URDF text. sensor: the kind of
    /// camera, `"structured-light"` (the defaults) or `"tof"` (time of flight: the
    /// flying-pixel filter on), as `track --sensor`. config: a dict or JSON text of
    /// TrackerConfig fields, merged over the sensor's settings object by object.
    #[new]
    #[pyo3(signature = (camera, *, background = None, skeleton = None, config = None, sensor = "structured-light"))]
    fn new(
        py: Python<'_>,
        camera: &Camera,
        background: Option<Bound<'_, PyUntypedArray>>,
        skeleton: Option<Bound<'_, PyAny>>,
        config: Option<Bound<'_, PyAny>>,
        sensor: &str,
    ) -> PyResult<Self> {
        let cam = camera.inner;
        let sensor = geoskel_core::Sensor::from_name(sensor).ok_or_else(|| {
            let names: Vec<&str> = geoskel_core::Sensor::ALL.iter().map(|k| k.name()).collect();
            raise(
                py,
                "ConfigError",
                format!(
                    "sensor: expected one of {}, got {sensor:?}",
                    names.join(", ")
                ),
            )
        })?;
        let base = TrackerConfig::for_sensor(sensor);
        let config: TrackerConfig = match config {
            None => base,
            Some(c) => {
                let text: String = if c.is_instance_of::<PyDict>() {
                    py.import("json")?.call_method1("dumps", (c,))?.extract()?
                } else {
                    c.extract().map_err(|_| {
                        PyTypeError::new_err("config: expected a dict or a JSON string")
                    })?
                };
                base.with_json_overrides(&text, std::path::Path::new("config"))
                    .map_err(|e| raise(py, "ConfigError", e.to_string()))?
            }
        };
        let model = match skeleton {
            None => geoskel_core::skeleton::SkeletonModel::default_body(),
            Some(s) => {
                let text: String = s.str()?.extract()?;
                if text.trim_start().starts_with('<') {
                    geoskel_core::skeleton::SkeletonModel::from_urdf_str(&text).py(py)?
                } else {
                    let p = PathBuf::from(&text);
                    if !p.exists() {
                        return Err(PyFileNotFoundError::new_err(format!(
                            "{text}: no such URDF file"
                        )));
                    }
                    geoskel_core::skeleton::SkeletonModel::from_urdf_file(&p).py(py)?
                }
            }
        };
        let bg = match background {
            Some(bg) => {
                check_shape(py, "background", &bg, &cam, None)?;
                let mut v = Vec::with_capacity(cam.pixels());
                if let Ok(u) = bg.cast::<numpy::PyArrayDyn<u16>>() {
                    let ro = u
                        .try_readonly()
                        .map_err(|e| PyTypeError::new_err(e.to_string()))?;
                    v.extend(ro.as_array().iter().copied());
                } else {
                    fill_from_metres(py, "background", &bg, &cam, &mut v)?;
                }
                Some(v)
            }
            None => None,
        };
        let t = Tracker {
            inner: geoskel_core::Tracker::with_model(config, cam, bg.as_deref(), model).py(py)?,
            camera: cam,
            depth_buf: Vec::with_capacity(cam.pixels()),
            gray8_buf: Vec::new(),
            gray16_buf: Vec::new(),
            rgb_buf: Vec::new(),
            frames: 0,
            copied: false,
        };
        Ok(t)
    }

    /// Tracks one frame. depth: (H, W) uint16 in the camera's depth units (not
    /// copied when C-contiguous) or float32 in metres (converted; NaN, infinite and
    /// non-positive values are no measurement). intensity: (H, W) uint8 or uint16
    /// gray, or (H, W, 3) uint8 RGB, pixel-aligned. stamp_ns: the frame's time
    /// (default: frames so far over the camera's fps). The GIL is released while
    /// tracking.
    #[pyo3(signature = (depth, intensity = None, *, stamp_ns = None))]
    fn track(
        &mut self,
        py: Python<'_>,
        depth: Bound<'_, PyUntypedArray>,
        intensity: Option<Bound<'_, PyUntypedArray>>,
        stamp_ns: Option<i64>,
    ) -> PyResult<Pose> {
        let stamp =
            stamp_ns.unwrap_or_else(|| (self.frames as f64 * 1e9 / self.camera.fps).round() as i64);
        // Depth: borrowed (uint16, contiguous) or converted into depth_buf.
        check_shape(py, "depth", &depth, &self.camera, None)?;
        let mut pose = geoskel_core::Pose::default();
        let cam = self.camera;
        let u16_arr = depth.cast::<numpy::PyArrayDyn<u16>>().ok();
        let ro_depth = match &u16_arr {
            Some(a) => Some(
                a.try_readonly()
                    .map_err(|e| PyTypeError::new_err(e.to_string()))?,
            ),
            None => None,
        };
        let mut depth_copy = std::mem::take(&mut self.depth_buf);
        let (d, mut copied): (&[u16], bool) = match (&u16_arr, &ro_depth) {
            (Some(a), Some(ro)) => elements(a, ro, &mut depth_copy),
            _ => {
                fill_from_metres(py, "depth", &depth, &cam, &mut depth_copy)?;
                (depth_copy.as_slice(), true)
            }
        };
        // Intensity, likewise.
        let mut g8 = std::mem::take(&mut self.gray8_buf);
        let mut g16 = std::mem::take(&mut self.gray16_buf);
        let mut rgb = std::mem::take(&mut self.rgb_buf);
        let a8;
        let ro8;
        let a16;
        let ro16;
        let inten: Option<Intensity<'_>> = match &intensity {
            None => None,
            Some(i) => {
                let dt = dtype_name(i);
                let nd = i.ndim();
                if nd == 3 {
                    check_shape(py, "intensity", i, &cam, Some(3))?;
                } else {
                    check_shape(py, "intensity", i, &cam, None)?;
                }
                if let Ok(a) = i.cast::<numpy::PyArrayDyn<u8>>() {
                    a8 = a.clone();
                    ro8 = a8
                        .try_readonly()
                        .map_err(|e| PyTypeError::new_err(e.to_string()))?;
                    if nd == 3 {
                        let (s, c) = elements(&a8, &ro8, &mut rgb);
                        copied |= c;
                        Some(Intensity::Rgb8(s))
                    } else {
                        let (s, c) = elements(&a8, &ro8, &mut g8);
                        copied |= c;
                        Some(Intensity::Gray8(s))
                    }
                } else if let (Ok(a), 2) = (i.cast::<numpy::PyArrayDyn<u16>>(), nd) {
                    a16 = a.clone();
                    ro16 = a16
                        .try_readonly()
                        .map_err(|e| PyTypeError::new_err(e.to_string()))?;
                    let (s, c) = elements(&a16, &ro16, &mut g16);
                    copied |= c;
                    Some(Intensity::Gray16(s))
                } else {
                    return Err(raise(
                        py,
                        "DtypeError",
                        format!("intensity: expected uint8 or uint16 gray (H, W), or uint8 RGB (H, W, 3), got {dt} of shape {}", shape_of(i)),
                    ));
                }
            }
        };
        let tracker = &mut self.inner;
        let r = py.detach(|| tracker.track(d, inten, stamp, &mut pose));
        self.depth_buf = depth_copy;
        self.gray8_buf = g8;
        self.gray16_buf = g16;
        self.rgb_buf = rgb;
        r.py(py)?;
        self.frames += 1;
        self.copied = copied;
        Ok(Pose { inner: pose })
    }

    /// The tracker's state after the last frame.
    #[getter]
    fn state(&self) -> &'static str {
        self.inner.state().as_str()
    }
    /// The camera.
    #[getter]
    fn camera(&self) -> Camera {
        Camera { inner: self.camera }
    }
    /// Frames tracked so far.
    #[getter]
    fn frames(&self) -> u64 {
        self.frames
    }
    /// Whether the last frame's arrays had to be copied or converted (False for
    /// C-contiguous uint16 depth and uint8 / uint16 intensity).
    #[getter]
    fn last_input_copied(&self) -> bool {
        self.copied
    }
    /// The person's measures once calibrated: height, arm span and τ, metres.
    #[getter]
    fn measures<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        match self.inner.measures() {
            None => Ok(None),
            Some(m) => {
                let d = PyDict::new(py);
                d.set_item("height_m", m.height_m)?;
                d.set_item("span_m", m.span_m)?;
                d.set_item("tau_m", m.tau_m)?;
                Ok(Some(d))
            }
        }
    }
    /// Back to the start: calibrating, no history.
    fn reset(&mut self) {
        self.inner.reset();
        self.frames = 0;
    }
}

/// float32 metres into the camera's depth units (NaN, infinite, non-positive and
/// out-of-range values as 0 = no measurement); any other dtype is a DtypeError.
fn fill_from_metres(
    py: Python<'_>,
    what: &str,
    a: &Bound<'_, PyUntypedArray>,
    cam: &Intrinsics,
    buf: &mut Vec<u16>,
) -> PyResult<()> {
    let f = a.cast::<numpy::PyArrayDyn<f32>>().map_err(|_| {
        raise(
            py,
            "DtypeError",
            format!(
                "{what}: expected uint16 (depth units of {} m) or float32 (metres), got {}",
                cam.depth_unit_m,
                dtype_name(a)
            ),
        )
    })?;
    let ro = f
        .try_readonly()
        .map_err(|e| PyTypeError::new_err(e.to_string()))?;
    let k = 1.0 / cam.depth_unit_m as f32;
    buf.clear();
    buf.extend(ro.as_array().iter().map(|&m| {
        let v = m * k;
        if v.is_finite() && v > 0.0 && v < 65535.5 {
            v.round() as u16
        } else {
            0
        }
    }));
    Ok(())
}

// ---------------------------------------------------------------- recordings

/// One frame of a recording.
#[pyclass(module = "geoskel._geoskel", frozen)]
struct Frame {
    #[pyo3(get)]
    index: usize,
    #[pyo3(get)]
    stamp_ns: i64,
    /// (H, W) uint16 depth in the camera's units.
    #[pyo3(get)]
    depth: Py<PyArray2<u16>>,
    /// (H, W) uint8 / uint16 gray or (H, W, 3) uint8 RGB, or None.
    #[pyo3(get)]
    intensity: Option<Py<PyAny>>,
    /// Synthetic frames: the true joints, (16, 3) float32; else None.
    #[pyo3(get)]
    ground_truth: Option<Py<PyArray2<f32>>>,
}

#[pymethods]
impl Frame {
    fn __repr__(&self) -> String {
        format!("Frame(index={}, stamp_ns={})", self.index, self.stamp_ns)
    }
}

fn frame_to_py(py: Python<'_>, f: CoreFrame, cam: &Intrinsics) -> PyResult<Frame> {
    let (h, w) = (cam.height as usize, cam.width as usize);
    let depth = Array2::from_shape_vec((h, w), f.depth)
        .map_err(|e| raise(py, "ShapeError", e.to_string()))?
        .into_pyarray(py)
        .unbind();
    let intensity = match f.intensity {
        None => None,
        Some(IntensityBuf::Gray8(v)) => Some(
            Array2::from_shape_vec((h, w), v)
                .map_err(|e| raise(py, "ShapeError", e.to_string()))?
                .into_pyarray(py)
                .into_any()
                .unbind(),
        ),
        Some(IntensityBuf::Gray16(v)) => Some(
            Array2::from_shape_vec((h, w), v)
                .map_err(|e| raise(py, "ShapeError", e.to_string()))?
                .into_pyarray(py)
                .into_any()
                .unbind(),
        ),
        Some(IntensityBuf::Rgb8(v)) => Some(
            numpy::ndarray::Array3::from_shape_vec((h, w, 3), v)
                .map_err(|e| raise(py, "ShapeError", e.to_string()))?
                .into_pyarray(py)
                .into_any()
                .unbind(),
        ),
    };
    Ok(Frame {
        index: f.index,
        stamp_ns: f.stamp_ns,
        depth,
        intensity,
        ground_truth: None,
    })
}

enum Source {
    Folder(FolderRecording),
    Mcap(McapRecording),
}

/// A recording, a folder of FORMATS.md or a ROS 2 MCAP file: iterate it for its
/// frames (each iteration starts at the beginning; MCAP files are streamed).
#[pyclass(module = "geoskel._geoskel", unsendable)]
struct Recording {
    source: Source,
    path: PathBuf,
}

/// Opens a recording folder or an `.mcap` file.
#[pyfunction]
#[pyo3(signature = (path, *, depth_topic = None, intensity_topic = None, camera_info_topic = None, camera = None))]
fn open_recording(
    py: Python<'_>,
    path: PathBuf,
    depth_topic: Option<String>,
    intensity_topic: Option<String>,
    camera_info_topic: Option<String>,
    camera: Option<Camera>,
) -> PyResult<Recording> {
    if !path.exists() {
        return Err(PyFileNotFoundError::new_err(format!(
            "{}: no such recording (expected a recording folder or an .mcap file)",
            path.display()
        )));
    }
    let source = if path.is_dir() {
        Source::Folder(FolderRecording::open(&path).py(py)?)
    } else {
        let sel = TopicSelect {
            depth: depth_topic,
            intensity: intensity_topic,
            camera_info: camera_info_topic,
            camera: camera.map(|c| c.inner),
            ..TopicSelect::default()
        };
        Source::Mcap(McapRecording::open(&path, &sel).py(py)?)
    };
    Ok(Recording { source, path })
}

#[pymethods]
impl Recording {
    /// The camera.
    #[getter]
    fn camera(&self) -> Camera {
        Camera {
            inner: match &self.source {
                Source::Folder(r) => *r.camera(),
                Source::Mcap(r) => *r.camera(),
            },
        }
    }
    /// The file or folder.
    #[getter]
    fn path(&self) -> PathBuf {
        self.path.clone()
    }
    /// The background depth (H, W) uint16, or None.
    #[getter]
    fn background<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyArray2<u16>>>> {
        let (bg, cam) = match &self.source {
            Source::Folder(r) => (r.background(), *r.camera()),
            Source::Mcap(r) => (r.background(), *r.camera()),
        };
        bg.map(|b| {
            Array2::from_shape_vec((cam.height as usize, cam.width as usize), b.to_vec())
                .map(|a| a.into_pyarray(py))
                .map_err(|e| raise(py, "ShapeError", e.to_string()))
        })
        .transpose()
    }
    /// MCAP: the depth, intensity and camera info topics read.
    #[getter]
    fn topics(&self) -> Option<(String, Option<String>, Option<String>)> {
        match &self.source {
            Source::Folder(_) => None,
            Source::Mcap(r) => Some((
                r.depth_topic().to_string(),
                r.intensity_topic().map(str::to_string),
                r.camera_info_topic().map(str::to_string),
            )),
        }
    }
    /// MCAP: take the background from the first image on `topic`.
    fn use_background_topic(&mut self, py: Python<'_>, topic: &str) -> PyResult<()> {
        match &mut self.source {
            Source::Mcap(r) => r.background_from_topic(topic).py(py),
            Source::Folder(_) => Err(PyTypeError::new_err(
                "a recording folder has no topics (its background is background.png)",
            )),
        }
    }
    /// Frames in a folder; an MCAP file is streamed and has no length (TypeError).
    fn __len__(&self) -> PyResult<usize> {
        match &self.source {
            Source::Folder(r) => Ok(r.len()),
            Source::Mcap(_) => Err(PyTypeError::new_err(
                "an MCAP recording is streamed; its length is known only at its end",
            )),
        }
    }
    fn __iter__(&self, py: Python<'_>) -> PyResult<RecordingIter> {
        let source = match &self.source {
            Source::Folder(r) => IterSource::Folder(r.clone(), 0),
            Source::Mcap(r) => IterSource::Mcap(Box::new(r.frames().py(py)?), *r.camera()),
        };
        Ok(RecordingIter { source })
    }
    fn __repr__(&self) -> String {
        format!("Recording({:?})", self.path.display().to_string())
    }
}

enum IterSource {
    Folder(FolderRecording, usize),
    Mcap(Box<McapFrames>, Intrinsics),
}

/// The frames of a recording, in order.
#[pyclass(module = "geoskel._geoskel", unsendable)]
struct RecordingIter {
    source: IterSource,
}

#[pymethods]
impl RecordingIter {
    fn __iter__(slf: PyRef<'_, Self>) -> PyRef<'_, Self> {
        slf
    }
    fn __next__(&mut self, py: Python<'_>) -> PyResult<Frame> {
        let mut f = CoreFrame::default();
        match &mut self.source {
            IterSource::Folder(r, i) => {
                if *i >= r.len() {
                    return Err(PyStopIteration::new_err(()));
                }
                r.read_frame(*i, &mut f).py(py)?;
                *i += 1;
                frame_to_py(py, f, r.camera())
            }
            IterSource::Mcap(m, cam) => {
                if !m.next_frame(&mut f).py(py)? {
                    return Err(PyStopIteration::new_err(()));
                }
                frame_to_py(py, f, cam)
            }
        }
    }
}

// ---------------------------------------------------------------- synthetic

/// A synthetic person performing a scripted motion in front of a wall, rendered as
/// a depth camera sees it (the renderer of the tests and benchmarks).
#[pyclass(module = "geoskel._geoskel", frozen)]
struct SyntheticScene {
    scene: geoskel_core::synth::Scene,
}

#[pymethods]
impl SyntheticScene {
    /// profile: "kinect" (640×480, 30 fps) or "tof" (204×204, 10 fps); body:
    /// "short", "average" or "tall"; motion: wave, arms_raised, hand_front,
    /// arms_cross, punch, kick, squat or step_sideways (after one second of T-pose).
    #[new]
    #[pyo3(signature = (profile = "tof", body = "average", motion = "wave", *, seed = 7))]
    fn new(py: Python<'_>, profile: &str, body: &str, motion: &str, seed: u64) -> PyResult<Self> {
        use geoskel_core::synth::{BodyShape, CameraProfile, Motion, Scene};
        let p = CameraProfile::from_name(profile).ok_or_else(|| {
            raise(
                py,
                "ConfigError",
                format!("profile: expected \"kinect\" or \"tof\", got {profile:?}"),
            )
        })?;
        let b = match body {
            "short" => BodyShape::SHORT,
            "average" => BodyShape::AVERAGE,
            "tall" => BodyShape::TALL,
            other => {
                return Err(raise(
                    py,
                    "ConfigError",
                    format!("body: expected \"short\", \"average\" or \"tall\", got {other:?}"),
                ))
            }
        };
        let m = Motion::from_name(motion).ok_or_else(|| {
            raise(py, "ConfigError", format!("motion: expected one of wave, arms_raised, hand_front, arms_cross, punch, kick, squat, step_sideways, got {motion:?}"))
        })?;
        let mut scene = Scene::new(p, b, m);
        scene.seed = seed;
        Ok(SyntheticScene { scene })
    }
    /// The camera.
    #[getter]
    fn camera(&self) -> Camera {
        Camera {
            inner: self.scene.profile.intrinsics(),
        }
    }
    /// One second of T-pose and five of motion, in frames.
    #[getter]
    fn default_frames(&self) -> usize {
        self.scene.default_frames()
    }
    /// The empty scene's depth, (H, W) uint16 millimetres.
    fn background<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<u16>>> {
        let k = self.scene.profile.intrinsics();
        let bg = self.scene.render_background();
        Array2::from_shape_vec((k.height as usize, k.width as usize), bg.depth)
            .map(|a| a.into_pyarray(py))
            .map_err(|e| raise(py, "ShapeError", e.to_string()))
    }
    /// Frame `index`, with its true joints as `ground_truth`.
    fn render(&self, py: Python<'_>, index: usize) -> PyResult<Frame> {
        let k = self.scene.profile.intrinsics();
        let r = py.detach(|| self.scene.render(index));
        let gt = r.skeleton.as_ref().map(|s| points(py, &s.joints).unbind());
        let intensity = match r.intensity {
            geoskel_core::synth::IntensityImage::Rgb8(v) => IntensityBuf::Rgb8(v),
            geoskel_core::synth::IntensityImage::Gray16(v) => IntensityBuf::Gray16(v),
        };
        let f = CoreFrame {
            index,
            stamp_ns: (index as f64 * 1e9 / k.fps).round() as i64,
            log_time_ns: 0,
            depth: r.depth,
            intensity: Some(intensity),
        };
        let mut out = frame_to_py(py, f, &k)?;
        out.ground_truth = gt;
        Ok(out)
    }
}

// ---------------------------------------------------------------- writing

/// Writes poses to a `.jsonl` (JSON Lines) or `.mcap` (/geoskel/pose and
/// /geoskel/markers) file; a context manager.
#[pyclass(module = "geoskel._geoskel", unsendable)]
struct PoseWriter {
    jsonl: Option<std::io::BufWriter<std::fs::File>>,
    mcap: Option<PoseMcapWriter>,
    path: PathBuf,
    timings: bool,
    line: String,
}

#[pymethods]
impl PoseWriter {
    #[new]
    #[pyo3(signature = (path, *, timings = true, frame_id = ""))]
    fn new(py: Python<'_>, path: PathBuf, timings: bool, frame_id: &str) -> PyResult<Self> {
        let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("");
        let (jsonl, mcap) = match ext {
            "jsonl" => (
                Some(std::io::BufWriter::new(
                    std::fs::File::create(&path)
                        .map_err(|e| to_py(py, geoskel_core::Error::io(&path, e)))?,
                )),
                None,
            ),
            "mcap" => (None, Some(PoseMcapWriter::create(&path, frame_id).py(py)?)),
            _ => {
                return Err(raise(
                    py,
                    "ConfigError",
                    format!(
                        "{}: expected a file ending in .jsonl or .mcap, got {ext:?}",
                        path.display()
                    ),
                ))
            }
        };
        Ok(PoseWriter {
            jsonl,
            mcap,
            path,
            timings,
            line: String::new(),
        })
    }
    /// Appends one pose (MCAP: at its stamp).
    fn write(&mut self, py: Python<'_>, pose: &Pose) -> PyResult<()> {
        use std::io::Write;
        let opts = PoseStreamOptions {
            timings: self.timings,
        };
        if let Some(w) = self.jsonl.as_mut() {
            self.line.clear();
            geoskel_core::io::write_pose_line(&mut self.line, &pose.inner, opts);
            w.write_all(self.line.as_bytes())
                .map_err(|e| to_py(py, geoskel_core::Error::io(&self.path, e)))?;
        } else if let Some(w) = self.mcap.as_mut() {
            w.write(&pose.inner, pose.inner.stamp_ns.max(0) as u64, opts)
                .py(py)?;
        } else {
            return Err(PyOSError::new_err(format!(
                "{}: the writer is closed",
                self.path.display()
            )));
        }
        Ok(())
    }
    /// Finishes and closes the file.
    fn close(&mut self, py: Python<'_>) -> PyResult<()> {
        use std::io::Write;
        if let Some(mut w) = self.jsonl.take() {
            w.flush()
                .map_err(|e| to_py(py, geoskel_core::Error::io(&self.path, e)))?;
        }
        if let Some(w) = self.mcap.take() {
            w.finish().py(py)?;
        }
        Ok(())
    }
    fn __enter__(slf: PyRef<'_, Self>) -> PyRef<'_, Self> {
        slf
    }
    #[pyo3(signature = (*_exc))]
    fn __exit__(&mut self, py: Python<'_>, _exc: &Bound<'_, PyTuple>) -> PyResult<bool> {
        self.close(py)?;
        Ok(false)
    }
}

// ---------------------------------------------------------------- module

#[pymodule]
fn _geoskel(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Camera>()?;
    m.add_class::<Pose>()?;
    m.add_class::<Tracker>()?;
    m.add_class::<Frame>()?;
    m.add_class::<Recording>()?;
    m.add_class::<RecordingIter>()?;
    m.add_class::<SyntheticScene>()?;
    m.add_class::<PoseWriter>()?;
    m.add_function(wrap_pyfunction!(open_recording, m)?)?;
    m.add(
        "JOINT_NAMES",
        PyTuple::new(m.py(), geoskel_core::JOINT_NAMES)?,
    )?;
    m.add(
        "LANDMARK_NAMES",
        PyTuple::new(m.py(), geoskel_core::LANDMARK_NAMES)?,
    )?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
