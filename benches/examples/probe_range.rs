use geoskel_benches::prepare;
use geoskel_core::geodesic::{geodesic_fast, BucketQueue, GeodesicMap, RadixHeap};
use geoskel_core::graph::{build_graph, Graph};
use geoskel_core::synth::CameraProfile;
fn main() {
    let reps: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(2000);
    let p = prepare(CameraProfile::Kinect, 1);
    let t = &p.tracker;
    let fg = t.foreground();
    let n = fg.width * fg.height;
    let mut graph = Graph::new(fg.width, fg.height);
    let inv_f = 1.0 / t.camera().fx.min(t.camera().fy) as f32;
    build_graph(&t.config().graph, fg, inv_f, &mut graph);
    let src = t.center_pixel().unwrap() as usize;
    let mut heap = RadixHeap::new(n);
    let mut map = GeodesicMap::new(n);
    let mut q = BucketQueue::new(n);
    let t0 = std::time::Instant::now();
    for _ in 0..reps {
        geodesic_fast(&graph, src, &mut q, &mut heap, &mut map);
    }
    let dt = t0.elapsed().as_secs_f64() / reps as f64;
    let mut h = 0u64;
    for &u in map.reached() {
        h = h
            .wrapping_mul(31)
            .wrapping_add(map.dist[u as usize].to_bits() as u64 ^ u as u64);
    }
    println!(
        "{:.1} us per run, settled {}, hash {h:x}",
        dt * 1e6,
        map.settled
    );
}
