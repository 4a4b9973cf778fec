//! Camera intrinsics and the pixel / camera-frame conversions of FORMATS.md.
//!
//! The camera frame is the optical one (x right, y down, z forward), in metres.
//! Pixel `(u, v)` is column `u`, row `v`; integer coordinates are pixel centres.

use crate::error::{Error, Result};

/// Pinhole intrinsics of a depth camera, as in `camera.json`.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "io", derive(serde::Serialize, serde::Deserialize))]
pub struct Intrinsics {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Focal length along x, pixels.
    pub fx: f64,
    /// Focal length along y, pixels.
    pub fy: f64,
    /// Principal point x, pixels.
    pub cx: f64,
    /// Principal point y, pixels.
    pub cy: f64,
    /// Metres per depth unit of 16-bit images (0.001 for millimetres).
    #[cfg_attr(feature = "io", serde(default = "default_depth_unit"))]
    pub depth_unit_m: f64,
    /// Frames per second.
    #[cfg_attr(feature = "io", serde(default = "default_fps"))]
    pub fps: f64,
}

#[cfg(feature = "io")]
fn default_depth_unit() -> f64 {
    0.001
}
#[cfg(feature = "io")]
fn default_fps() -> f64 {
    30.0
}

/// The largest image side accepted (pixels); larger values are taken for corrupt input.
pub const MAX_IMAGE_SIDE: u32 = 8192;

impl Intrinsics {
    /// A 32×24 camera for the tests that only need a tracker to be made.
    #[cfg(test)]
    pub(crate) fn tiny_for_tests() -> Intrinsics {
        Intrinsics {
            width: 32,
            height: 24,
            fx: 30.0,
            fy: 30.0,
            cx: 16.0,
            cy: 12.0,
            depth_unit_m: 0.001,
            fps: 30.0,
        }
    }

    /// Checks every field.
    ///
    /// Fails with [`Error::Intrinsics`] naming the first bad field: sizes of 3 to
    /// [`MAX_IMAGE_SIDE`] pixels, finite positive focal lengths, a finite principal
    /// point, a positive depth unit and frame rate.
    pub fn validate(&self) -> Result<()> {
        let side = |field, v: u32| {
            if !(3..=MAX_IMAGE_SIDE).contains(&v) {
                Err(Error::Intrinsics {
                    field,
                    expected: "an image side of 3 to 8192 pixels",
                    got: v as f64,
                })
            } else {
                Ok(())
            }
        };
        side("width", self.width)?;
        side("height", self.height)?;
        let positive = |field, v: f64, expected| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(Error::Intrinsics {
                    field,
                    expected,
                    got: v,
                })
            }
        };
        positive("fx", self.fx, "a finite focal length > 0 pixels")?;
        positive("fy", self.fy, "a finite focal length > 0 pixels")?;
        positive(
            "depth_unit_m",
            self.depth_unit_m,
            "a finite unit > 0 metres",
        )?;
        positive("fps", self.fps, "a finite rate > 0 frames per second")?;
        for (field, v) in [("cx", self.cx), ("cy", self.cy)] {
            if !v.is_finite() || v.abs() > 4.0 * MAX_IMAGE_SIDE as f64 {
                return Err(Error::Intrinsics {
                    field,
                    expected: "a finite principal point",
                    got: v,
                });
            }
        }
        Ok(())
    }

    /// Number of pixels, `width × height`.
    pub fn pixels(&self) -> usize {
        self.width as usize * self.height as usize
    }

    /// The single-precision projection used on the hot path.
    pub fn projection(&self) -> Projection {
        Projection {
            inv_fx: (1.0 / self.fx) as f32,
            inv_fy: (1.0 / self.fy) as f32,
            fx: self.fx as f32,
            fy: self.fy as f32,
            cx: self.cx as f32,
            cy: self.cy as f32,
        }
    }
}

/// Precomputed single-precision pinhole projection.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Projection {
    /// 1 / fx.
    pub inv_fx: f32,
    /// 1 / fy.
    pub inv_fy: f32,
    /// fx.
    pub fx: f32,
    /// fy.
    pub fy: f32,
    /// cx.
    pub cx: f32,
    /// cy.
    pub cy: f32,
}

impl Projection {
    /// The projection of focal length `f` pixels (both axes) and principal point
    /// `(cx, cy)`.
    pub fn pinhole(f: f32, cx: f32, cy: f32) -> Projection {
        Projection {
            inv_fx: 1.0 / f,
            inv_fy: 1.0 / f,
            fx: f,
            fy: f,
            cx,
            cy,
        }
    }

    /// The camera-frame point of pixel `(u, v)` at depth `z` metres.
    #[inline]
    pub fn camera_from_pixel(&self, u: f32, v: f32, z: f32) -> [f32; 3] {
        [
            (u - self.cx) * z * self.inv_fx,
            (v - self.cy) * z * self.inv_fy,
            z,
        ]
    }

    /// The pixel `(u, v)` a camera-frame point projects to (`None` behind the camera).
    #[inline]
    pub fn pixel_from_camera(&self, p: [f32; 3]) -> Option<[f32; 2]> {
        if p[2] > 0.0 {
            Some([
                self.fx * p[0] / p[2] + self.cx,
                self.fy * p[1] / p[2] + self.cy,
            ])
        } else {
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn kinect() -> Intrinsics {
        Intrinsics {
            width: 640,
            height: 480,
            fx: 575.8,
            fy: 575.8,
            cx: 319.5,
            cy: 239.5,
            depth_unit_m: 0.001,
            fps: 30.0,
        }
    }

    #[test]
    fn round_trip() {
        let p = kinect().projection();
        let x = p.camera_from_pixel(100.0, 400.0, 2.5);
        let uv = p.pixel_from_camera(x).unwrap();
        assert!((uv[0] - 100.0).abs() < 1e-3 && (uv[1] - 400.0).abs() < 1e-3);
        // x to the right, y down.
        assert!(x[0] < 0.0 && x[1] > 0.0);
    }

    #[test]
    fn bad_focal_length_names_field() {
        for bad in [0.0, -5.0, f64::NAN, f64::INFINITY] {
            let mut k = kinect();
            k.fy = bad;
            match k.validate() {
                Err(Error::Intrinsics { field: "fy", .. }) => {}
                other => panic!("expected fy error, got {other:?}"),
            }
        }
        assert!(kinect().validate().is_ok());
    }
}
