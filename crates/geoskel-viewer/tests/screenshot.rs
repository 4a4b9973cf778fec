//! The viewer in a real window: started under Xvfb (Mesa's software OpenGL) on a
//! fixture, a screenshot after some frames, and the pixels checked for the depth
//! view (many colours of the depth colour map), the skeleton's bones (yellow) and
//! joints (red). Needs `Xvfb` on the PATH (`.ci/run` installs it); set
//! `GEOSKEL_SKIP_GUI_TESTS=1` to skip on a machine without it.

use std::io::Read;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

mod common;
use common::{fixture, pose_stream, tmp};

struct Xvfb {
    child: Child,
    display: String,
}

impl Drop for Xvfb {
    /// SIGTERM first, so that Xvfb removes its socket and lock file (a SIGKILLed
    /// server leaves both behind in /tmp); SIGKILL if it has not gone in 5 s.
    fn drop(&mut self) {
        let _ = Command::new("kill")
            .args(["-TERM", &self.child.id().to_string()])
            .status();
        let t0 = Instant::now();
        while t0.elapsed() < Duration::from_secs(5) {
            if let Ok(Some(_)) = self.child.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// An X server of its own for each test. Xvfb chooses a free display itself and
/// writes its number to standard output (`-displayfd 1`) only once it accepts
/// connections, so there is no race with a stale socket in /tmp/.X11-unix and no
/// clash between tests running at once.
fn xvfb() -> Option<Xvfb> {
    if std::env::var_os("GEOSKEL_SKIP_GUI_TESTS").is_some() {
        eprintln!("GEOSKEL_SKIP_GUI_TESTS set: not starting Xvfb");
        return None;
    }
    let mut child = Command::new("Xvfb")
        .args([
            "-displayfd",
            "1",
            "-screen",
            "0",
            "1400x900x24",
            "-nolisten",
            "tcp",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("Xvfb: not found; install xvfb (or set GEOSKEL_SKIP_GUI_TESTS=1)");
    // Read the display number on a thread, so that a server that never reports
    // one fails the test after 20 s instead of hanging it.
    let mut stdout = child.stdout.take().unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let mut line = Vec::new();
        let mut b = [0u8; 1];
        while let Ok(1) = stdout.read(&mut b) {
            if b[0] == b'\n' {
                break;
            }
            line.push(b[0]);
        }
        let _ = tx.send(String::from_utf8_lossy(&line).trim().to_string());
        // Keep the pipe open (and drained) while the server runs.
        let mut rest = Vec::new();
        let _ = stdout.read_to_end(&mut rest);
    });
    let number = rx.recv_timeout(Duration::from_secs(20)).unwrap_or_default();
    if number.is_empty() || !number.bytes().all(|b| b.is_ascii_digit()) {
        let _ = child.kill();
        let _ = child.wait();
        let mut err = String::new();
        if let Some(mut e) = child.stderr.take() {
            let _ = e.read_to_string(&mut err);
        }
        panic!("Xvfb did not report a display within 20 s (got {number:?})\n{err}");
    }
    // Its log is not needed once it runs; drain it so that it never blocks.
    if let Some(mut e) = child.stderr.take() {
        std::thread::spawn(move || {
            let mut sink = Vec::new();
            let _ = e.read_to_end(&mut sink);
        });
    }
    Some(Xvfb {
        child,
        display: format!(":{number}"),
    })
}

/// Runs the viewer to its end (it closes itself); its standard output.
fn viewer(x: &Xvfb, args: &[&str]) -> String {
    let mut child = Command::new(env!("CARGO_BIN_EXE_geoskel-viewer"))
        .args(args)
        .env("DISPLAY", &x.display)
        .env("LIBGL_ALWAYS_SOFTWARE", "1")
        .env_remove("WAYLAND_DISPLAY")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if t0.elapsed() > Duration::from_secs(180) {
            let _ = child.kill();
            panic!("the viewer did not close by itself within 180 s");
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    let mut out = String::new();
    let mut err = String::new();
    child
        .stdout
        .take()
        .unwrap()
        .read_to_string(&mut out)
        .unwrap();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    assert!(status.success(), "viewer failed: {status}\n{out}\n{err}");
    assert!(!err.contains("panicked"), "{err}");
    out
}

struct Shot {
    w: usize,
    h: usize,
    px: Vec<u8>,
}

impl Shot {
    fn read(p: &Path) -> Shot {
        let img = image::open(p).unwrap().to_rgb8();
        Shot {
            w: img.width() as usize,
            h: img.height() as usize,
            px: img.into_raw(),
        }
    }
    fn at(&self, x: usize, y: usize) -> [u8; 3] {
        let i = (y * self.w + x) * 3;
        [self.px[i], self.px[i + 1], self.px[i + 2]]
    }
    /// Pixels of a rectangle (fractions of the window) for which `f` holds.
    fn count(&self, x0: f32, x1: f32, y0: f32, y1: f32, f: impl Fn([u8; 3]) -> bool) -> usize {
        let (xa, xb) = ((x0 * self.w as f32) as usize, (x1 * self.w as f32) as usize);
        let (ya, yb) = ((y0 * self.h as f32) as usize, (y1 * self.h as f32) as usize);
        let mut n = 0;
        for y in ya..yb {
            for x in xa..xb {
                if f(self.at(x, y)) {
                    n += 1;
                }
            }
        }
        n
    }
}

fn near(c: [u8; 3], want: [u8; 3], tol: i32) -> bool {
    (0..3).all(|k| (c[k] as i32 - want[k] as i32).abs() <= tol)
}

fn colourful(c: [u8; 3]) -> bool {
    let max = *c.iter().max().unwrap() as i32;
    let min = *c.iter().min().unwrap() as i32;
    max - min > 60
}

#[test]
fn the_viewer_draws_the_depth_view_and_the_skeleton() {
    let Some(x) = xvfb() else { return };
    let shot = tmp("kinect.png");
    let fx = fixture("kinect_short_kick");
    let out = viewer(
        &x,
        &[
            fx.to_str().unwrap(),
            "--screenshot",
            shot.to_str().unwrap(),
            "--after",
            "20",
            "--width",
            "1280",
            "--height",
            "800",
        ],
    );
    assert!(out.contains("viewer: screenshot"), "{out}");
    assert!(
        out.contains("fps shown") && out.contains("tracker median"),
        "{out}"
    );
    let s = Shot::read(&shot);
    assert_eq!((s.w, s.h), (1280, 800));
    // Not blank: the image view (left half of the window) is mostly depth colours.
    let img_px = s.count(0.0, 0.45, 0.1, 0.85, colourful);
    let area = (0.45 * 0.75 * (s.w * s.h) as f32) as usize;
    assert!(
        img_px > area / 3,
        "depth view: {img_px} colourful pixels of {area}"
    );
    let mut colours = std::collections::HashSet::new();
    for y in (80..680).step_by(3) {
        for xx in (0..576).step_by(3) {
            colours.insert(s.at(xx, y));
        }
    }
    assert!(colours.len() > 40, "only {} colours", colours.len());
    // The skeleton over it: bones (255, 230, 0) and joints (255, 40, 40), in the
    // image view and in the 3D view.
    let bone = |c| near(c, [255, 230, 0], 40);
    let joint = |c| near(c, [255, 40, 40], 40);
    let bones_2d = s.count(0.0, 0.45, 0.0, 1.0, bone);
    let joints_2d = s.count(0.0, 0.45, 0.0, 1.0, joint);
    let bones_3d = s.count(0.47, 0.87, 0.0, 1.0, bone);
    assert!(bones_2d > 500, "bones in the image view: {bones_2d} px");
    assert!(joints_2d > 150, "joints in the image view: {joints_2d} px");
    assert!(bones_3d > 300, "bones in the 3D view: {bones_3d} px");
    // The state says tracking (green text in the side panel).
    let green = s.count(0.87, 1.0, 0.0, 0.15, |c| near(c, [90, 220, 90], 30));
    assert!(green > 20, "no 'tracking' in the side panel ({green} px)");
}

#[test]
fn overlays_a_recorded_pose_stream_and_an_unreadable_file() {
    let Some(x) = xvfb() else { return };
    // The overlays on (geodesic map, segment maps, flow): still drawn, still a
    // skeleton.
    let shot = tmp("tof.png");
    let fx = fixture("tof_average_wave");
    let out = viewer(
        &x,
        &[
            fx.to_str().unwrap(),
            "--screenshot",
            shot.to_str().unwrap(),
            "--after",
            "30",
            "--overlay",
            "geodesic,segments,flow",
        ],
    );
    assert!(out.contains("viewer: screenshot"), "{out}");
    let s = Shot::read(&shot);
    assert!(s.count(0.0, 0.45, 0.0, 1.0, |c| near(c, [255, 230, 0], 40)) > 200);
    // The geodesic bands darken the colour map in rings: many colours on the body.
    assert!(s.count(0.0, 0.45, 0.1, 0.85, colourful) > 5000);

    // A recorded pose stream instead of live tracking.
    let poses = tmp("poses.jsonl");
    std::fs::write(&poses, pose_stream(&fx)).unwrap();
    let shot = tmp("recorded.png");
    let out = viewer(
        &x,
        &[
            fx.to_str().unwrap(),
            "--poses",
            poses.to_str().unwrap(),
            "--screenshot",
            shot.to_str().unwrap(),
            "--after",
            "30",
        ],
    );
    assert!(out.contains("viewer: screenshot"), "{out}");
    let s = Shot::read(&shot);
    assert!(s.count(0.0, 0.45, 0.0, 1.0, |c| near(c, [255, 230, 0], 40)) > 200);

    // A file it cannot read: a message (and the viewer closes cleanly), no crash.
    let bad = tmp("broken.mcap");
    std::fs::write(&bad, b"\x89MCAP0\r\nthis is not an mcap file").unwrap();
    let out = viewer(
        &x,
        &[
            bad.to_str().unwrap(),
            "--screenshot",
            tmp("bad.png").to_str().unwrap(),
        ],
    );
    assert!(out.contains("Could not open"), "{out}");

    // No recording: the file dialog, listing the fixtures' folder.
    let out = Command::new(env!("CARGO_BIN_EXE_geoskel-viewer"))
        .args([
            "--screenshot",
            tmp("dialog.png").to_str().unwrap(),
            "--after",
            "3",
        ])
        .current_dir(fixture(""))
        .env("DISPLAY", &x.display)
        .output()
        .unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("viewer: screenshot") && text.contains("no recording opened"),
        "{text}"
    );
    let s = Shot::read(&tmp("dialog.png"));
    // Light text on the dark window: the dialog's lines.
    assert!(
        s.count(0.0, 0.5, 0.0, 0.3, |c| c[0] > 150
            && c[1] > 150
            && c[2] > 150)
            > 300
    );
}
