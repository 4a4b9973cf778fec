//! The geodesic distances of one Kinect 2 m frame (the waving person, 48,000
//! foreground pixels) timed alone, for quick A/B runs of two builds taken in turn:
//! `cargo run --release -p geoskel-benches --example geodesic -- [runs]` prints the
//! median time of `runs` (default 400) runs of the bucket-queue Dijkstra and of the
//! binary-heap reference on the same graph (the yardstick: its code does not change).

use geoskel_benches::prepare_scene;
use geoskel_core::geodesic::{geodesic_fast, reference, BucketQueue, Csr, GeodesicMap, RadixHeap};
use geoskel_core::graph::{build_graph, Graph};
use geoskel_core::synth::{BodyShape, CameraProfile, Motion, Scene};
use std::hint::black_box;
use std::time::Instant;

fn main() {
    let runs: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(400);
    let mut scene = Scene::new(CameraProfile::Kinect, BodyShape::AVERAGE, Motion::Wave);
    scene.distance_m = 2.0;
    let p = prepare_scene(scene, 1);
    let t = &p.tracker;
    let fg = t.foreground();
    let n = fg.width * fg.height;
    let src = t.center_pixel().expect("centre") as usize;
    let k = t.block_camera();
    let mut graph = Graph::new(fg.width, fg.height);
    build_graph(
        &t.config().graph,
        fg,
        1.0 / k.fx.min(k.fy) as f32,
        &mut graph,
    );
    let (mut q, mut heap, mut map) = (BucketQueue::new(n), RadixHeap::new(n), GeodesicMap::new(n));
    let csr = Csr::from_grid(&graph);
    let median = |f: &mut dyn FnMut()| {
        let mut ts: Vec<f64> = (0..runs)
            .map(|_| {
                let t0 = Instant::now();
                f();
                t0.elapsed().as_secs_f64() * 1e3
            })
            .collect();
        ts.sort_by(|a, b| a.total_cmp(b));
        ts[ts.len() / 2]
    };
    let fast = median(&mut || geodesic_fast(black_box(&graph), src, &mut q, &mut heap, &mut map));
    let yard = median(&mut || {
        black_box(reference::dijkstra(black_box(&csr), src));
    });
    println!(
        "{} foreground px, {} settled: bucket queue {fast:.3} ms, binary-heap reference {yard:.3} ms",
        fg.count, map.settled
    );
}
