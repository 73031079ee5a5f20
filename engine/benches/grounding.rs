//! Grounding cost per detector frame with 50 entities in view: `cargo bench --bench grounding`.
//!
//! A camera looks at a 10 x 5 grid of cup-sized boxes 2-4 m away (depth rendered for their
//! front faces), the detector reports all 50 every frame with small jitter, and the user has
//! asked for a thermos with the LLM enabled (so candidates are scored and requests built).
//! Timed side by side, frame by frame: the whole `GroundStage::on_detections` (placing boxes
//! with depth, projecting 50 entities, association, view scoring, fusion and the gate), and the
//! depth placement of the 50 boxes alone, which any grounding must do: the difference is what
//! association and voting cost. Times vary on shared machines: compare the two from one run.

use std::time::Instant;

use glam::Vec3;
use touvigation::frames::FrameStore;
use touvigation::ground::extract::measure_box;
use touvigation::ground::{GroundStage, Wanted};
use touvigation::input::{CameraFrame, DepthSize, Detection, Detections, Intrinsics, Pose, TrackingState};

const W: u32 = 256;
const H: u32 = 192;
const WARM_FRAMES: usize = 30;
const TIMED_FRAMES: usize = 600;

fn intrinsics() -> Intrinsics {
    Intrinsics { fx: 1440.0, fy: 1440.0, cx: 960.0, cy: 720.0, width_px: 1920, height_px: 1440 }
}

fn objects() -> Vec<(Vec3, Vec3)> {
    let mut v = Vec::new();
    for row in 0..5 {
        for col in 0..10 {
            let z = -2.0 - 0.4 * row as f32;
            let x = (col as f32 - 4.5) * 0.22 * (-z / 2.0);
            let y = -0.5 + 0.18 * row as f32;
            v.push((Vec3::new(x, y, z), Vec3::new(0.035, 0.09, 0.035)));
        }
    }
    v
}

fn frame(t: f64, objs: &[(Vec3, Vec3)]) -> CameraFrame {
    let k = intrinsics().scaled_to(W, H);
    let mut depth = vec![6.0f32; (W * H) as usize];
    for v in 0..H {
        for u in 0..W {
            let ray = k.unproject(u as f32 + 0.5, v as f32 + 0.5, 1.0);
            for (c, h) in objs {
                let d = -(c.z + h.z);
                let p = ray * d;
                let i = (v * W + u) as usize;
                if (p.x - c.x).abs() <= h.x && (p.y - c.y).abs() <= h.y && d < depth[i] {
                    depth[i] = d;
                }
            }
        }
    }
    CameraFrame {
        timestamp_s: t,
        world_from_camera: Pose::IDENTITY,
        intrinsics: intrinsics(),
        tracking: TrackingState::Normal,
        depth_size: Some(DepthSize { width_px: W, height_px: H }),
        depth_m: depth,
        confidence: vec![2; (W * H) as usize],
    }
}

fn boxes(objs: &[(Vec3, Vec3)], jitter: f32) -> Vec<Detection> {
    let k = intrinsics();
    objs.iter()
        .enumerate()
        .map(|(i, (c, h))| {
            let front = -(c.z + h.z);
            let a = k.project(Vec3::new(c.x - h.x, c.y + h.y, -front)).unwrap_or_default();
            let b = k.project(Vec3::new(c.x + h.x, c.y - h.y, -front)).unwrap_or_default();
            let j = jitter * if i % 2 == 0 { 1.0 } else { -1.0 };
            Detection {
                label: if i % 3 == 0 { "bottle" } else { "cup" }.into(),
                score: 0.6 + 0.006 * i as f32,
                box_norm: [a.x / 1920.0 + j, a.y / 1440.0 + j, b.x / 1920.0 + j, b.y / 1440.0 - j],
            }
        })
        .collect()
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

fn main() {
    let objs = objects();
    let mut frames = FrameStore::default();
    let mut stage = GroundStage::default();
    stage.set_llm_enabled(true);
    let _ = stage.set_wanted(Some(Wanted::new("thermos cup")));
    let base = frame(0.0, &objs);
    let (mut whole_us, mut place_us) = (Vec::new(), Vec::new());
    let mut requests = 0usize;
    for i in 0..WARM_FRAMES + TIMED_FRAMES {
        let t = 0.1 * i as f64;
        let mut f = base.clone();
        f.timestamp_s = 100.0 + t;
        frames.push(t, f);
        let dets = Detections { frame_timestamp_s: 100.0 + t, items: boxes(&objs, 0.0005 * ((i % 5) as f32 - 2.0)) };
        let depth = frames.depth_at(dets.frame_timestamp_s, 0.01).cloned();
        // Alternate which is timed first so both see the same cache state on average.
        let time_place = |out: &mut Vec<f64>| {
            let started = Instant::now();
            if let Some(d) = &depth {
                for det in &dets.items {
                    std::hint::black_box(measure_box(d, det.box_norm));
                }
            }
            out.push(started.elapsed().as_secs_f64() * 1e6);
        };
        if i % 2 == 0 {
            time_place(&mut place_us);
        }
        let started = Instant::now();
        let events = stage.on_detections(t, &dets, &frames, Some(-1.3), false);
        let elapsed = started.elapsed().as_secs_f64() * 1e6;
        if i % 2 == 1 {
            time_place(&mut place_us);
        }
        requests += events.iter().filter(|e| matches!(e, touvigation::ground::GroundEvent::LlmRequest(_))).count();
        if i >= WARM_FRAMES {
            whole_us.push(elapsed);
        }
    }
    let entities = stage.entities().len();
    let place_us: Vec<f64> = place_us.split_off(WARM_FRAMES.min(place_us.len()));
    let mut whole = whole_us;
    let mut place = place_us;
    whole.sort_by(f64::total_cmp);
    place.sort_by(f64::total_cmp);
    let (wm, pm) = (percentile(&whole, 0.5), percentile(&place, 0.5));
    println!("grounding, 50 boxes a frame, {entities} entities tracked, {requests} LLM requests built, {TIMED_FRAMES} timed frames");
    println!("on_detections (all)     median {wm:>8.1} us   p99 {:>8.1} us", percentile(&whole, 0.99));
    println!("depth placement alone   median {pm:>8.1} us   p99 {:>8.1} us", percentile(&place, 0.99));
    println!(
        "association + voting    median {:>8.1} us ({:.2}x the placement; {:.1} % of a 60 Hz frame)",
        wm - pm,
        (wm - pm) / pm.max(1e-9),
        100.0 * wm / 16_667.0
    );
    assert_eq!(entities, objs.len(), "every box is one entity");
}
