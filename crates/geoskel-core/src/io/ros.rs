//! The ROS 2 messages geoskel reads and writes, in CDR: `sensor_msgs/msg/Image`,
//! `sensor_msgs/msg/CameraInfo` and `visualization_msgs/msg/MarkerArray`, with their
//! message definitions as `ros2 bag` stores them in an MCAP schema (`ros2msg`).

use super::cdr::{CdrError, CdrReader, CdrWriter};

/// `builtin_interfaces/msg/Time` as nanoseconds.
pub fn stamp_ns(sec: i32, nanosec: u32) -> i64 {
    sec as i64 * 1_000_000_000 + nanosec as i64
}

/// Nanoseconds as `(sec, nanosec)`.
pub fn stamp_parts(ns: i64) -> (i32, u32) {
    let sec = ns.div_euclid(1_000_000_000);
    (sec as i32, ns.rem_euclid(1_000_000_000) as u32)
}

/// A decoded `sensor_msgs/msg/Image`, borrowing its pixel data.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImageView<'a> {
    /// `header.stamp`, nanoseconds.
    pub stamp_ns: i64,
    /// `header.frame_id`.
    pub frame_id: &'a str,
    /// Rows.
    pub height: u32,
    /// Columns.
    pub width: u32,
    /// `encoding` (`16UC1`, `32FC1`, `mono8`, ...).
    pub encoding: &'a str,
    /// `is_bigendian`.
    pub big_endian: bool,
    /// Bytes per row.
    pub step: u32,
    /// The pixels.
    pub data: &'a [u8],
}

/// Reads an Image message.
pub fn parse_image(data: &[u8]) -> Result<ImageView<'_>, CdrError> {
    let mut r = CdrReader::new(data)?;
    let sec = r.i32("header.stamp.sec")?;
    let nsec = r.u32("header.stamp.nanosec")?;
    let frame_id = r.string("header.frame_id")?;
    let height = r.u32("height")?;
    let width = r.u32("width")?;
    let encoding = r.string("encoding")?;
    let big_endian = r.u8("is_bigendian")? != 0;
    let step = r.u32("step")?;
    let data = r.bytes("data")?;
    Ok(ImageView {
        stamp_ns: stamp_ns(sec, nsec),
        frame_id,
        height,
        width,
        encoding,
        big_endian,
        step,
        data,
    })
}

/// Bytes per pixel of an image encoding geoskel reads, `None` for others.
pub fn bytes_per_pixel(encoding: &str) -> Option<usize> {
    Some(match encoding {
        "16UC1" | "mono16" => 2,
        "32FC1" => 4,
        "mono8" | "8UC1" => 1,
        "rgb8" | "bgr8" => 3,
        _ => return None,
    })
}

impl ImageView<'_> {
    /// Checks the row layout: `step` at least `width × bytes per pixel` and the data
    /// holding `height` rows of `step` bytes. Returns the bytes per pixel.
    pub fn check_layout(&self) -> Result<usize, String> {
        let bpp = bytes_per_pixel(self.encoding).ok_or_else(|| {
            format!(
                "expected an image encoding of 16UC1 or 32FC1 (depth), mono8, mono16, rgb8 or bgr8 (intensity), got {:?}",
                self.encoding
            )
        })?;
        let row = self.width as usize * bpp;
        if (self.step as usize) < row {
            return Err(format!(
                "expected a row step of at least {row} bytes ({} pixels of {bpp} bytes), got {}",
                self.width, self.step
            ));
        }
        let need = self.step as usize * self.height as usize;
        if self.data.len() < need {
            return Err(format!(
                "expected {need} bytes of pixels ({} rows of {} bytes), got {}",
                self.height,
                self.step,
                self.data.len()
            ));
        }
        Ok(bpp)
    }

    /// The rows' pixel bytes, without the padding past `width`.
    fn rows(&self, bpp: usize) -> impl Iterator<Item = &[u8]> {
        let row = self.width as usize * bpp;
        let step = self.step as usize;
        (0..self.height as usize).map(move |y| &self.data[y * step..y * step + row])
    }

    /// Depth in millimetres into `out` (resized): 16UC1 as it is, 32FC1 metres
    /// rounded to millimetres, NaN, infinite, non-positive and out-of-range values
    /// (over 65.535 m) as 0 = no measurement.
    pub fn depth_mm(&self, out: &mut Vec<u16>) -> Result<(), String> {
        let bpp = self.check_layout()?;
        out.clear();
        out.reserve(self.width as usize * self.height as usize);
        match self.encoding {
            "16UC1" | "mono16" => {
                for row in self.rows(bpp) {
                    out.extend(row.chunks_exact(2).map(|c| {
                        if self.big_endian {
                            u16::from_be_bytes([c[0], c[1]])
                        } else {
                            u16::from_le_bytes([c[0], c[1]])
                        }
                    }));
                }
            }
            "32FC1" => {
                for row in self.rows(bpp) {
                    out.extend(row.chunks_exact(4).map(|c| {
                        let b = [c[0], c[1], c[2], c[3]];
                        let m = if self.big_endian {
                            f32::from_be_bytes(b)
                        } else {
                            f32::from_le_bytes(b)
                        };
                        let mm = m * 1000.0;
                        if mm.is_finite() && mm > 0.0 && mm < 65535.5 {
                            mm.round() as u16
                        } else {
                            0
                        }
                    }));
                }
            }
            other => {
                return Err(format!(
                    "expected a depth image encoded 16UC1 (millimetres) or 32FC1 (metres), got {other:?}"
                ))
            }
        }
        Ok(())
    }

    /// An intensity image: mono8 / 8UC1 and mono16 / 16UC1 as gray, rgb8 as it is,
    /// bgr8 turned to RGB.
    pub fn intensity(&self, out: &mut super::IntensityBuf) -> Result<(), String> {
        use super::IntensityBuf;
        let bpp = self.check_layout()?;
        match self.encoding {
            "mono8" | "8UC1" => {
                let mut v = match std::mem::replace(out, IntensityBuf::Gray8(Vec::new())) {
                    IntensityBuf::Gray8(v) | IntensityBuf::Rgb8(v) => v,
                    IntensityBuf::Gray16(_) => Vec::new(),
                };
                v.clear();
                for row in self.rows(bpp) {
                    v.extend_from_slice(row);
                }
                *out = IntensityBuf::Gray8(v);
            }
            "mono16" | "16UC1" => {
                let mut v = match std::mem::replace(out, IntensityBuf::Gray8(Vec::new())) {
                    IntensityBuf::Gray16(v) => v,
                    _ => Vec::new(),
                };
                self.depth_mm(&mut v)?;
                *out = IntensityBuf::Gray16(v);
            }
            "rgb8" | "bgr8" => {
                let mut v = match std::mem::replace(out, IntensityBuf::Gray8(Vec::new())) {
                    IntensityBuf::Gray8(v) | IntensityBuf::Rgb8(v) => v,
                    IntensityBuf::Gray16(_) => Vec::new(),
                };
                v.clear();
                for row in self.rows(bpp) {
                    if self.encoding == "rgb8" {
                        v.extend_from_slice(row);
                    } else {
                        for c in row.chunks_exact(3) {
                            v.extend_from_slice(&[c[2], c[1], c[0]]);
                        }
                    }
                }
                *out = IntensityBuf::Rgb8(v);
            }
            other => {
                return Err(format!(
                    "expected an intensity image encoded mono8, mono16, rgb8 or bgr8, got {other:?}"
                ))
            }
        }
        Ok(())
    }
}

/// Writes an Image message into `w` (reset first).
#[allow(clippy::too_many_arguments)]
pub fn write_image(
    w: &mut CdrWriter,
    stamp_ns: i64,
    frame_id: &str,
    width: u32,
    height: u32,
    encoding: &str,
    step: u32,
    data: &[u8],
) {
    w.reset();
    let (s, n) = stamp_parts(stamp_ns);
    w.i32(s);
    w.u32(n);
    w.string(frame_id);
    w.u32(height);
    w.u32(width);
    w.string(encoding);
    w.u8(0);
    w.u32(step);
    w.bytes(data);
}

/// The fields of `sensor_msgs/msg/CameraInfo` geoskel uses.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraInfo {
    /// `header.stamp`, nanoseconds.
    pub stamp_ns: i64,
    /// `header.frame_id`.
    pub frame_id: String,
    /// Rows.
    pub height: u32,
    /// Columns.
    pub width: u32,
    /// `plumb_bob`, `rational_polynomial`, `equidistant`, or empty.
    pub distortion_model: String,
    /// Distortion coefficients.
    pub d: Vec<f64>,
    /// The 3×3 camera matrix, row major.
    pub k: [f64; 9],
}

/// Reads a CameraInfo message (the fields after `k` are not needed).
pub fn parse_camera_info(data: &[u8]) -> Result<CameraInfo, CdrError> {
    let mut r = CdrReader::new(data)?;
    let sec = r.i32("header.stamp.sec")?;
    let nsec = r.u32("header.stamp.nanosec")?;
    let frame_id = r.string("header.frame_id")?.to_string();
    let height = r.u32("height")?;
    let width = r.u32("width")?;
    let distortion_model = r.string("distortion_model")?.to_string();
    let mut d = Vec::new();
    r.f64_seq("d", &mut d)?;
    let mut k = [0.0; 9];
    for v in &mut k {
        *v = r.f64("k")?;
    }
    Ok(CameraInfo {
        stamp_ns: stamp_ns(sec, nsec),
        frame_id,
        height,
        width,
        distortion_model,
        d,
        k,
    })
}

/// Writes a CameraInfo message (R identity, P = [K | 0], no binning, full ROI).
pub fn write_camera_info(w: &mut CdrWriter, info: &CameraInfo) {
    w.reset();
    let (s, n) = stamp_parts(info.stamp_ns);
    w.i32(s);
    w.u32(n);
    w.string(&info.frame_id);
    w.u32(info.height);
    w.u32(info.width);
    w.string(&info.distortion_model);
    w.u32(info.d.len() as u32);
    for &v in &info.d {
        w.f64(v);
    }
    for &v in &info.k {
        w.f64(v);
    }
    for v in [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0] {
        w.f64(v);
    }
    let k = &info.k;
    for v in [
        k[0], k[1], k[2], 0.0, k[3], k[4], k[5], 0.0, k[6], k[7], k[8], 0.0,
    ] {
        w.f64(v);
    }
    w.u32(0);
    w.u32(0);
    for _ in 0..4 {
        w.u32(0);
    }
    w.u8(0);
}

/// The pinhole projection of a distortion model: for each pixel of the undistorted
/// image (same size, camera matrix K), the pixel of the distorted one it comes from
/// (nearest), or `u32::MAX` outside. `None` when there is no distortion to undo.
/// Fails for a model geoskel does not know, naming it.
pub fn undistort_map(info: &CameraInfo) -> Result<Option<Vec<u32>>, String> {
    let d = |i: usize| info.d.get(i).copied().unwrap_or(0.0);
    if info.d.iter().all(|&v| v == 0.0) {
        return Ok(None);
    }
    if info.d.iter().any(|v| !v.is_finite()) {
        return Err(format!(
            "expected finite distortion coefficients, got {:?}",
            info.d
        ));
    }
    let model = info.distortion_model.as_str();
    let (fx, fy, cx, cy) = (info.k[0], info.k[4], info.k[2], info.k[5]);
    let distort: Box<dyn Fn(f64, f64) -> (f64, f64)> = match model {
        "plumb_bob" | "rational_polynomial" => {
            let (k1, k2, p1, p2, k3) = (d(0), d(1), d(2), d(3), d(4));
            let (k4, k5, k6) = (d(5), d(6), d(7));
            Box::new(move |x, y| {
                let r2 = x * x + y * y;
                let r4 = r2 * r2;
                let r6 = r4 * r2;
                let radial = (1.0 + k1 * r2 + k2 * r4 + k3 * r6) / (1.0 + k4 * r2 + k5 * r4 + k6 * r6);
                (
                    x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
                    y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y,
                )
            })
        }
        "equidistant" => {
            let (k1, k2, k3, k4) = (d(0), d(1), d(2), d(3));
            Box::new(move |x, y| {
                let r = (x * x + y * y).sqrt();
                if r < 1e-12 {
                    return (x, y);
                }
                let t = r.atan();
                let t2 = t * t;
                let td = t * (1.0 + k1 * t2 + k2 * t2 * t2 + k3 * t2 * t2 * t2 + k4 * t2 * t2 * t2 * t2);
                (x * td / r, y * td / r)
            })
        }
        other => {
            return Err(format!(
                "expected the distortion model plumb_bob, rational_polynomial or equidistant (or zero coefficients), got {other:?} with coefficients {:?}",
                info.d
            ))
        }
    };
    let (w, h) = (info.width as usize, info.height as usize);
    let mut map = vec![u32::MAX; w * h];
    for v in 0..h {
        for u in 0..w {
            let x = (u as f64 - cx) / fx;
            let y = (v as f64 - cy) / fy;
            let (xd, yd) = distort(x, y);
            let (us, vs) = ((fx * xd + cx).round(), (fy * yd + cy).round());
            if us >= 0.0 && vs >= 0.0 && (us as usize) < w && (vs as usize) < h {
                map[v * w + u] = (vs as usize * w + us as usize) as u32;
            }
        }
    }
    Ok(Some(map))
}

/// One `visualization_msgs/msg/Marker` of the skeleton's drawing.
pub struct MarkerSpec<'a> {
    /// Namespace.
    pub ns: &'a str,
    /// Id within it.
    pub id: i32,
    /// `type` (5 LINE_LIST, 7 SPHERE_LIST).
    pub kind: i32,
    /// `action` (0 ADD, 3 DELETEALL).
    pub action: i32,
    /// `scale` (x for lines; x, y, z for spheres).
    pub scale: [f64; 3],
    /// `color` RGBA.
    pub color: [f32; 4],
    /// `points`.
    pub points: &'a [[f32; 3]],
}

/// Writes a MarkerArray of `markers`, all with the header (`stamp_ns`, `frame_id`).
pub fn write_marker_array(
    w: &mut CdrWriter,
    stamp_ns: i64,
    frame_id: &str,
    markers: &[MarkerSpec],
) {
    w.reset();
    w.u32(markers.len() as u32);
    let (s, n) = stamp_parts(stamp_ns);
    for m in markers {
        w.i32(s);
        w.u32(n);
        w.string(frame_id);
        w.string(m.ns);
        w.i32(m.id);
        w.i32(m.kind);
        w.i32(m.action);
        // pose: position, orientation (identity).
        for v in [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0] {
            w.f64(v);
        }
        for v in m.scale {
            w.f64(v);
        }
        for v in m.color {
            w.f32(v);
        }
        // lifetime 0 = forever, frame_locked false.
        w.i32(0);
        w.u32(0);
        w.u8(0);
        w.u32(m.points.len() as u32);
        for p in m.points {
            for &c in p {
                w.f64(c as f64);
            }
        }
        // colors, text, mesh_resource, mesh_use_embedded_materials.
        w.u32(0);
        w.string("");
        w.string("");
        w.u8(0);
    }
}

const SEP: &str =
    "================================================================================\n";

const HEADER: &str = "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n";
const TIME: &str = "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n";

/// The `ros2msg` schema of `sensor_msgs/msg/Image`.
pub fn image_msgdef() -> String {
    format!(
        "std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\nuint8 is_bigendian\nuint32 step\nuint8[] data\n{SEP}{HEADER}{SEP}{TIME}"
    )
}

/// The `ros2msg` schema of `sensor_msgs/msg/CameraInfo`.
pub fn camera_info_msgdef() -> String {
    format!(
        "std_msgs/Header header\nuint32 height\nuint32 width\nstring distortion_model\nfloat64[] d\nfloat64[9] k\nfloat64[9] r\nfloat64[12] p\nuint32 binning_x\nuint32 binning_y\nRegionOfInterest roi\n{SEP}{HEADER}{SEP}{TIME}{SEP}MSG: sensor_msgs/RegionOfInterest\nuint32 x_offset\nuint32 y_offset\nuint32 height\nuint32 width\nbool do_rectify\n"
    )
}

/// The `ros2msg` schema of `visualization_msgs/msg/MarkerArray` (ROS 2 Humble's
/// Marker).
pub fn marker_array_msgdef() -> String {
    format!(
        "Marker[] markers\n{SEP}MSG: visualization_msgs/Marker\nint32 ARROW=0\nint32 CUBE=1\nint32 SPHERE=2\nint32 CYLINDER=3\nint32 LINE_STRIP=4\nint32 LINE_LIST=5\nint32 CUBE_LIST=6\nint32 SPHERE_LIST=7\nint32 POINTS=8\nint32 TEXT_VIEW_FACING=9\nint32 MESH_RESOURCE=10\nint32 TRIANGLE_LIST=11\nint32 ADD=0\nint32 MODIFY=0\nint32 DELETE=2\nint32 DELETEALL=3\nstd_msgs/Header header\nstring ns\nint32 id\nint32 type\nint32 action\ngeometry_msgs/Pose pose\ngeometry_msgs/Vector3 scale\nstd_msgs/ColorRGBA color\nbuiltin_interfaces/Duration lifetime\nbool frame_locked\ngeometry_msgs/Point[] points\nstd_msgs/ColorRGBA[] colors\nstring text\nstring mesh_resource\nbool mesh_use_embedded_materials\n{SEP}{HEADER}{SEP}{TIME}{SEP}MSG: geometry_msgs/Pose\nPoint position\nQuaternion orientation\n{SEP}MSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z\n{SEP}MSG: geometry_msgs/Quaternion\nfloat64 x\nfloat64 y\nfloat64 z\nfloat64 w\n{SEP}MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n{SEP}MSG: std_msgs/ColorRGBA\nfloat32 r\nfloat32 g\nfloat32 b\nfloat32 a\n{SEP}MSG: builtin_interfaces/Duration\nint32 sec\nuint32 nanosec\n"
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn image_round_trip_with_padding_and_endianness() {
        let mut w = CdrWriter::new();
        // 3×2 16UC1, rows padded to 8 bytes.
        let mut data = vec![0u8; 16];
        for (i, v) in [1000u16, 2000, 3000, 4000, 5000, 6000].iter().enumerate() {
            let (y, x) = (i / 3, i % 3);
            data[y * 8 + 2 * x..y * 8 + 2 * x + 2].copy_from_slice(&v.to_le_bytes());
        }
        write_image(&mut w, 1_500_000_000, "cam", 3, 2, "16UC1", 8, &data);
        let img = parse_image(w.as_bytes()).unwrap();
        assert_eq!(
            (img.width, img.height, img.step, img.stamp_ns),
            (3, 2, 8, 1_500_000_000)
        );
        let mut out = Vec::new();
        img.depth_mm(&mut out).unwrap();
        assert_eq!(out, vec![1000, 2000, 3000, 4000, 5000, 6000]);
        // Big-endian pixels.
        let be = ImageView {
            big_endian: true,
            data: &[0x03, 0xe8],
            width: 1,
            height: 1,
            step: 2,
            ..img
        };
        be.depth_mm(&mut out).unwrap();
        assert_eq!(out, vec![1000]);
        // 32FC1 metres, NaN as no measurement.
        let f: Vec<u8> = [1.2345f32, f32::NAN, -1.0, 70.0]
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        let fl = ImageView {
            encoding: "32FC1",
            data: &f,
            width: 4,
            height: 1,
            step: 16,
            ..img
        };
        fl.depth_mm(&mut out).unwrap();
        assert_eq!(out, vec![1235, 0, 0, 0]);
        // Short data and a short step are refused.
        let short = ImageView { step: 4, ..img };
        assert!(short.depth_mm(&mut out).unwrap_err().contains("row step"));
        let cut = ImageView {
            data: &data[..10],
            ..img
        };
        assert!(cut
            .depth_mm(&mut out)
            .unwrap_err()
            .contains("bytes of pixels"));
        let odd = ImageView {
            encoding: "yuv422",
            ..img
        };
        assert!(odd.depth_mm(&mut out).unwrap_err().contains("yuv422"));
    }

    #[test]
    fn camera_info_round_trip_and_undistortion() {
        let info = CameraInfo {
            stamp_ns: 42,
            frame_id: "depth".into(),
            height: 4,
            width: 6,
            distortion_model: "plumb_bob".into(),
            d: vec![0.0; 5],
            k: [5.0, 0.0, 2.5, 0.0, 5.0, 1.5, 0.0, 0.0, 1.0],
        };
        let mut w = CdrWriter::new();
        write_camera_info(&mut w, &info);
        assert_eq!(parse_camera_info(w.as_bytes()).unwrap(), info);
        assert_eq!(undistort_map(&info).unwrap(), None);
        let barrel = CameraInfo {
            d: vec![-0.2, 0.0, 0.0, 0.0, 0.0],
            ..info.clone()
        };
        let map = undistort_map(&barrel).unwrap().unwrap();
        // The centre maps to itself, corners inward.
        assert_eq!(map[6 + 2], 6 + 2);
        let unknown = CameraInfo {
            distortion_model: "kannala".into(),
            ..barrel
        };
        assert!(undistort_map(&unknown).unwrap_err().contains("kannala"));
    }
}
