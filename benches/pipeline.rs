//! Per-frame latency, one module per stage plus the full frame, in both camera
//! profiles. `cargo bench -p geoskel-benches`.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use geoskel_benches::prepare;
use geoskel_core::geodesic::{
    geodesic_fast, geodesic_grid, reference, BucketQueue, Csr, GeodesicMap, RadixHeap,
};
use geoskel_core::graph::{build_graph, Graph};
use geoskel_core::preprocess::{median_filter, Roi, SelectionNetwork};
use geoskel_core::synth::CameraProfile;
use geoskel_core::Pose;
use std::hint::black_box;

fn full_frame(c: &mut Criterion) {
    use geoskel_benches::{
        blocks, prepare_occluded, prepare_occluded_with, prepare_scene, prepare_scene_with,
    };
    use geoskel_core::synth::{BodyShape, Motion, Scene};
    let mut g = c.benchmark_group("frame");
    // Both profiles' waving person, and the case: a person at about 2 m
    // (Kinect, about 48,000 foreground pixels; `_blocks`: tracked as 320×240 blocks
    // of 2×2 pixels, about 12,000, `preprocess.max_width` 400); then the
    // frames where a hand lost in front of the body is carried by the flow.
    let near = |motion| {
        let mut s = Scene::new(CameraProfile::Kinect, BodyShape::AVERAGE, motion);
        s.distance_m = 2.0;
        s
    };
    let cases = [
        (prepare(CameraProfile::Kinect, 8), "kinect"),
        (prepare(CameraProfile::TimeOfFlight, 8), "tof"),
        (prepare_scene(near(Motion::Wave), 8), "kinect_2m"),
        (
            prepare_scene_with(near(Motion::Wave), 8, blocks(CameraProfile::Kinect)),
            "kinect_2m_blocks",
        ),
    ];
    let mut pose = Pose::default();
    for (mut p, name) in cases {
        g.throughput(Throughput::Elements(p.foreground as u64));
        let mut i = 0;
        g.bench_function(BenchmarkId::new("track", name), |b| {
            b.iter(|| {
                i = (i + 1) % p.frames.len();
                p.tracker
                    .track(
                        black_box(&p.frames[i]),
                        None,
                        i as i64 * 33_333_333,
                        &mut pose,
                    )
                    .unwrap();
            })
        });
    }
    for (name, scene, as_blocks) in [
        ("kinect_2m", near(Motion::HandFront), false),
        ("kinect_2m_blocks", near(Motion::HandFront), true),
        (
            "tof",
            Scene::new(
                CameraProfile::TimeOfFlight,
                BodyShape::AVERAGE,
                Motion::HandFront,
            ),
            false,
        ),
    ] {
        let o = if as_blocks {
            prepare_occluded_with(scene, 30, blocks(CameraProfile::Kinect))
        } else {
            prepare_occluded(scene, 30)
        };
        g.throughput(Throughput::Elements(o.foreground as u64));
        // Only the frames in which the flow runs are timed, in turn: the sequence
        // goes on from where the last sample left it (criterion calls the routine
        // anew for every sample), and starts again from the same state at its end,
        // so that every such frame counts, not just the first when a sample is one
        // iteration long.
        let mut t = o.start.clone();
        let mut k = 0;
        g.bench_function(BenchmarkId::new("track_with_flow", name), |b| {
            b.iter_custom(|iters| {
                let mut total = std::time::Duration::ZERO;
                let mut timed = 0u64;
                while timed < iters {
                    if k == o.frames.len() {
                        t.clone_from(&o.start);
                        k = 0;
                    }
                    let f = &o.frames[k];
                    let t0 = std::time::Instant::now();
                    t.track(
                        black_box(&f.depth),
                        Some(f.intensity_view()),
                        o.stamps[k],
                        &mut pose,
                    )
                    .unwrap();
                    let dt = t0.elapsed();
                    if o.with_flow[k] {
                        total += dt;
                        timed += 1;
                    }
                    k += 1;
                }
                total
            })
        });
    }
    g.finish();
}

fn median(c: &mut Criterion) {
    let mut g = c.benchmark_group("median");
    for profile in CameraProfile::ALL {
        let p = prepare(profile, 1);
        let k = p.tracker.camera();
        let (w, h) = (k.width as usize, k.height as usize);
        let roi = Roi {
            x0: 0,
            y0: 0,
            x1: w,
            y1: h,
        };
        let mut out = vec![0u16; w * h];
        g.throughput(Throughput::Elements((w * h) as u64));
        for r in [1usize, 2] {
            let net = SelectionNetwork::median((2 * r + 1) * (2 * r + 1));
            g.bench_function(
                BenchmarkId::new(format!("{}x{}", 2 * r + 1, 2 * r + 1), profile.name()),
                |b| b.iter(|| median_filter(&net, r, black_box(&p.frames[0]), w, h, roi, &mut out)),
            );
        }
    }
    g.finish();
}

/// The frames the stage benchmarks run on, each tracked once: both profiles'
/// waving person, and the Kinect one at 2 m (the 50,000-node frame: about
/// 48,000 foreground pixels); and that frame as 2×2 blocks (`_blocks`,
/// `preprocess.max_width` 400: about 12,000 nodes).
fn stage_cases() -> [(geoskel_benches::Prepared, &'static str); 4] {
    use geoskel_benches::{blocks, prepare_scene, prepare_scene_with};
    use geoskel_core::synth::{BodyShape, Motion, Scene};
    let mut near = Scene::new(CameraProfile::Kinect, BodyShape::AVERAGE, Motion::Wave);
    near.distance_m = 2.0;
    [
        (prepare(CameraProfile::Kinect, 1), "kinect"),
        (prepare(CameraProfile::TimeOfFlight, 1), "tof"),
        (prepare_scene(near.clone(), 1), "kinect_2m"),
        (
            prepare_scene_with(near, 1, blocks(CameraProfile::Kinect)),
            "kinect_2m_blocks",
        ),
    ]
}

fn graph_and_geodesic(c: &mut Criterion) {
    let mut g = c.benchmark_group("geodesic");
    let cases = stage_cases();
    for (p, name) in &cases {
        let t = &p.tracker;
        let fg = t.foreground();
        let n = fg.width * fg.height;
        let src = t.center_pixel().expect("centre") as usize;
        g.throughput(Throughput::Elements(fg.count as u64));
        let mut graph = Graph::new(fg.width, fg.height);
        let k = t.block_camera();
        let inv_f = 1.0 / k.fx.min(k.fy) as f32;
        // Built once here as well: the Dijkstra benchmarks below must not depend on
        // the graph benchmark having run (a filter can skip it, and they would time
        // an empty graph).
        build_graph(&t.config().graph, fg, inv_f, &mut graph);
        g.bench_function(BenchmarkId::new("graph", *name), |b| {
            b.iter(|| build_graph(&t.config().graph, black_box(fg), inv_f, &mut graph))
        });
        let mut heap = RadixHeap::new(n);
        let mut map = GeodesicMap::new(n);
        g.bench_function(BenchmarkId::new("radix_heap", *name), |b| {
            b.iter(|| geodesic_grid(black_box(&graph), src, &mut heap, &mut map))
        });
        let mut queue = BucketQueue::new(n);
        g.bench_function(BenchmarkId::new("bucket_queue", *name), |b| {
            b.iter(|| geodesic_fast(black_box(&graph), src, &mut queue, &mut heap, &mut map))
        });
        let csr = Csr::from_grid(&graph);
        g.bench_function(BenchmarkId::new("binary_heap_reference", *name), |b| {
            b.iter(|| reference::dijkstra(black_box(&csr), src))
        });
    }
    g.finish();
}

/// The primary landmarks' regions: `find_extremities` at the tracker's τ on its
/// own graph and distances of the frame just tracked (the regions' floods, tips
/// and areas), plain and with the peaks of shared regions split off.
fn landmarks(c: &mut Criterion) {
    use geoskel_core::landmarks::{find_extremities, ComponentScratch, Extremities};
    let mut g = c.benchmark_group("landmarks");
    let cases = stage_cases();
    for (p, name) in &cases {
        let t = &p.tracker;
        let (fg, graph, map) = (t.foreground(), t.graph(), t.geodesic());
        let tau = t.measures().expect("calibrated").tau_m;
        let k = t.block_camera();
        let inv = (1.0 / k.fx as f32, 1.0 / k.fy as f32);
        let mut scratch = ComponentScratch::new(fg.width * fg.height);
        let mut out = Extremities::default();
        g.throughput(Throughput::Elements(map.reached_beyond(tau).len() as u64));
        for (split, what) in [(false, "extremities"), (true, "extremities_split")] {
            g.bench_function(BenchmarkId::new(what, *name), |b| {
                b.iter(|| {
                    find_extremities(
                        &t.config().landmarks,
                        black_box(fg),
                        graph,
                        map,
                        tau,
                        inv,
                        split,
                        &mut scratch,
                        &mut out,
                    );
                    assert!(out.len >= 3, "{name}: {} regions", out.len);
                })
            });
        }
    }
    g.finish();
}

fn ik(c: &mut Criterion) {
    use geoskel_core::ik::{IkConfig, IkSolver};
    use geoskel_core::skeleton::SkeletonModel;
    let model = SkeletonModel::default_body();
    let d = model.dofs();
    let mut solver = IkSolver::new(model.clone(), IkConfig::default());
    let mut prev = vec![0.0; d];
    prev[2] = 2.5;
    let mut truth = prev.clone();
    for (j, v) in truth.iter_mut().enumerate().skip(6) {
        *v = 0.05 * ((j % 5) as f64 - 2.0);
    }
    let mut kin = model.kinematics();
    model.forward(&truth, &mut kin);
    let mut targets = [None; 16];
    for j in [0, 1, 3, 5, 6, 8, 9, 11, 12, 14, 15] {
        targets[j] = Some(kin.pos[model.joint_node(j)]);
    }
    let mut q = prev.clone();
    c.bench_function("ik/gauss_newton_31dof_11_targets", |b| {
        b.iter(|| {
            q.copy_from_slice(&prev);
            solver.solve(black_box(&targets), &[1.0; 16], &prev, &mut q)
        })
    });
}

/// The Horn–Schunck stage on two consecutive frames of a hand passing in front of
/// the body: over the person's box (what the tracker's region can grow to) and the
/// full image, the default three levels of 10 iterations (iterated down to
/// `finest_width`).
fn flow(c: &mut Criterion) {
    use geoskel_core::flow::{FlowConfig, FlowPyramid};
    use geoskel_core::occlusion::gray_into;
    use geoskel_core::synth::{BodyShape, Motion, Scene};
    let mut g = c.benchmark_group("flow");
    for profile in CameraProfile::ALL {
        let scene = Scene::new(profile, BodyShape::AVERAGE, Motion::HandFront);
        let k = profile.intrinsics();
        let (w, h) = (k.width as usize, k.height as usize);
        let bg = scene.render_background();
        let mut t = geoskel_core::Tracker::new(Default::default(), k, Some(&bg.depth)).unwrap();
        let i = (2.2 * k.fps) as usize;
        let mut grays = Vec::new();
        let mut pose = Pose::default();
        let mut roi = Roi::default();
        for f in [i, i + 1] {
            let fr = scene.render(f);
            t.track(&fr.depth, Some(fr.intensity_view()), 0, &mut pose)
                .unwrap();
            let fg = t.foreground();
            roi = fg.roi;
            let mut out = vec![0.0f32; w * h];
            let full = Roi {
                x0: 0,
                y0: 0,
                x1: w,
                y1: h,
            };
            gray_into(
                Some(fr.intensity_view()),
                fg,
                full,
                &mut None,
                0.0,
                &mut out,
            );
            grays.push(out);
        }
        let cfg = FlowConfig::default();
        let mut pyr = FlowPyramid::new(w, h, cfg.levels);
        for (name, r) in [
            ("person_box", roi),
            (
                "full_image",
                Roi {
                    x0: 0,
                    y0: 0,
                    x1: w,
                    y1: h,
                },
            ),
        ] {
            g.throughput(Throughput::Elements(r.area() as u64));
            g.bench_function(
                BenchmarkId::new(name, format!("{}_{}x{}", profile.name(), w, h)),
                |b| {
                    b.iter(|| {
                        pyr.mark_stale();
                        pyr.compute(&cfg, black_box(&grays[0]), black_box(&grays[1]), r)
                    })
                },
            );
        }
        // Where the default iterates on a coarser level only (images wider than
        // `finest_width`): the same box with the iterations down to full resolution.
        if w > cfg.finest_width {
            let full_res = FlowConfig {
                finest_width: 0,
                ..cfg.clone()
            };
            g.throughput(Throughput::Elements(roi.area() as u64));
            g.bench_function(
                BenchmarkId::new(
                    "person_box_full_resolution",
                    format!("{}_{}x{}", profile.name(), w, h),
                ),
                |b| {
                    b.iter(|| {
                        pyr.mark_stale();
                        pyr.compute(&full_res, black_box(&grays[0]), black_box(&grays[1]), roi)
                    })
                },
            );
        }
    }
    g.finish();
}

/// The host's memory latency, a second yardstick beside the binary-heap Dijkstra:
/// 100,000 dependent loads through a random cycle over 8 MiB (past this core's L2,
/// inside an idle L3). This machine's neighbours share its L3: when they fill it,
/// these loads go to memory and take several times as long, and the frames, which
/// move some 20 MB past the L2 each, slow down with them (see the README's speed
/// section), while code in the L1 and L2 does not.
fn host(c: &mut Criterion) {
    let n = 1usize << 21;
    // A single cycle through all n slots (Sattolo's shuffle), from a fixed seed.
    let mut next: Vec<u32> = (0..n as u32).collect();
    let mut s = 0x9E37_79B9_7F4A_7C15u64;
    for i in (1..n).rev() {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        next.swap(i, (s % i as u64) as usize);
    }
    let mut g = c.benchmark_group("host");
    g.bench_function("pointer_chase_8mib_100k", |b| {
        let mut p = 0u32;
        b.iter(|| {
            for _ in 0..100_000 {
                p = next[p as usize];
            }
            black_box(p)
        })
    });
    g.finish();
}

criterion_group!(
    benches,
    full_frame,
    median,
    graph_and_geodesic,
    landmarks,
    ik,
    flow,
    host
);
criterion_main!(benches);
