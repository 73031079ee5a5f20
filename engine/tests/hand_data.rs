//! The hand stage against real third-party data in ../shared/data (it must be there: these
//! tests fail, not skip, without it): MediaPipe's hand-landmarker expected outputs for joint
//! parsing and topology, and a real iPhone LiDAR frame for lifting 2D points to 3D.
#![cfg(not(target_arch = "wasm32"))]

use std::path::PathBuf;

use glam::Vec2;
use touvigation::input::{CameraFrame, DepthSize, HandJoint, HandPose, ImageOrigin, Intrinsics, Pose, TrackingState};
use touvigation::reach::hand::{canonical_joints, joint_index, lift, lift_hand, median_depth_3x3, top_left, HandPoint, INDEX_TIP};

fn data(rel: &str) -> PathBuf {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/data").join(rel);
    assert!(p.exists(), "reference data missing: {} (../shared must sit beside the repository)", p.display());
    p
}

/// MediaPipe's joint names in its landmark order.
const MEDIAPIPE: [&str; 21] = [
    "WRIST", "THUMB_CMC", "THUMB_MCP", "THUMB_IP", "THUMB_TIP", "INDEX_FINGER_MCP", "INDEX_FINGER_PIP", "INDEX_FINGER_DIP",
    "INDEX_FINGER_TIP", "MIDDLE_FINGER_MCP", "MIDDLE_FINGER_PIP", "MIDDLE_FINGER_DIP", "MIDDLE_FINGER_TIP", "RING_FINGER_MCP",
    "RING_FINGER_PIP", "RING_FINGER_DIP", "RING_FINGER_TIP", "PINKY_MCP", "PINKY_PIP", "PINKY_DIP", "PINKY_TIP",
];

/// The (x, y, z) of each `landmark { ... }` inside the block opened by `section {` (or the whole
/// file when `section` is empty).
fn landmarks(text: &str, section: &str) -> Vec<[f32; 3]> {
    let body = if section.is_empty() {
        text
    } else {
        let start = text.find(&format!("\n{section} {{")).or_else(|| text.starts_with(&format!("{section} {{")).then_some(0)).expect("section");
        &text[start..]
    };
    let mut out = Vec::new();
    for block in body.split("landmark {").skip(1) {
        let field = |name: &str| {
            block
                .lines()
                .map(str::trim)
                .find_map(|l| l.strip_prefix(&format!("{name}: ")))
                .and_then(|v| v.parse::<f32>().ok())
                .unwrap_or(0.0)
        };
        out.push([field("x"), field("y"), field("z")]);
        if out.len() == 21 {
            break;
        }
    }
    out
}

fn pose_of(points: &[[f32; 3]], named: bool) -> HandPose {
    let mut joints: Vec<HandJoint> = points
        .iter()
        .enumerate()
        .map(|(i, p)| HandJoint { x: p[0], y: p[1], confidence: 0.9, name: named.then(|| MEDIAPIPE[i].to_string()) })
        .collect();
    if named {
        joints.reverse(); // any order once named
    }
    HandPose { frame_timestamp_s: 1.0, chirality: None, origin: ImageOrigin::TopLeft, joints }
}

#[test]
fn mediapipe_names_and_order_give_the_same_canonical_joints() {
    for file in ["pointing_up_landmarks.pbtxt", "thumb_up_landmarks.pbtxt", "victory_landmarks.pbtxt", "fist_landmarks.pbtxt"] {
        let text = std::fs::read_to_string(data(&format!("mediapipe-hands/{file}"))).expect("read");
        let pts = landmarks(&text, "landmarks");
        assert_eq!(pts.len(), 21, "{file}");
        let plain = canonical_joints(&pose_of(&pts, false)).expect("ordered");
        let named = canonical_joints(&pose_of(&pts, true)).expect("named");
        for (a, b) in plain.iter().zip(&named) {
            assert_eq!((a.x, a.y), (b.x, b.y), "{file}");
        }
    }
    for (i, n) in MEDIAPIPE.iter().enumerate() {
        assert_eq!(joint_index(n), Some(i), "{n}");
    }
    // Apple Vision's names map to the same joints.
    assert_eq!(joint_index("indexTip"), Some(INDEX_TIP));
    assert_eq!(joint_index("VNHLKITIP"), Some(INDEX_TIP));
    assert_eq!(joint_index("littleMCP"), Some(17));
    assert_eq!(joint_index("elbow"), None);
}

#[test]
fn mediapipe_gestures_have_the_topology_our_joint_indices_assume() {
    let top = |file: &str| {
        let text = std::fs::read_to_string(data(&format!("mediapipe-hands/{file}"))).expect("read");
        let pose = pose_of(&landmarks(&text, "landmarks"), false);
        let joints = canonical_joints(&pose).expect("21 joints");
        let ys: Vec<f32> = joints.iter().map(|j| top_left(j, pose.origin).y).collect();
        (0..21).min_by(|a, b| ys[*a].total_cmp(&ys[*b])).unwrap_or(0)
    };
    // Pointing up: the index fingertip is the highest joint in the image; thumb up: the thumb tip.
    assert_eq!(top("pointing_up_landmarks.pbtxt"), INDEX_TIP);
    assert_eq!(top("thumb_up_landmarks.pbtxt"), 4);
    // World landmarks (metres): finger bones are a few centimetres and the palm under 12 cm.
    let text = std::fs::read_to_string(data("mediapipe-hands/pointing_up_landmarks.pbtxt")).expect("read");
    let w = landmarks(&text, "world_landmarks");
    let d = |a: usize, b: usize| ((w[a][0] - w[b][0]).powi(2) + (w[a][1] - w[b][1]).powi(2) + (w[a][2] - w[b][2]).powi(2)).sqrt();
    for (a, b) in [(5, 6), (6, 7), (7, 8), (9, 10), (13, 14), (17, 18), (2, 3), (3, 4)] {
        assert!((0.008..0.06).contains(&d(a, b)), "bone {a}-{b}: {}", d(a, b));
    }
    assert!((0.05..0.12).contains(&d(0, 9)), "wrist to middle knuckle {}", d(0, 9));
    // Vision's bottom-left origin is the same point as MediaPipe's top-left one flipped.
    let j = HandJoint { x: 0.25, y: 0.75, confidence: 1.0, name: None };
    assert_eq!(top_left(&j, ImageOrigin::BottomLeft), Vec2::new(0.25, 0.25));
    assert_eq!(top_left(&j, ImageOrigin::TopLeft), Vec2::new(0.25, 0.75));
}

fn arkit_frame() -> (CameraFrame, Vec<u16>) {
    let file = std::fs::File::open(data("arkit-frame/arkit_depth.png")).expect("open");
    let mut reader = png::Decoder::new(std::io::BufReader::new(file)).read_info().expect("png");
    let mut buf = vec![0; reader.output_buffer_size().expect("size")];
    let info = reader.next_frame(&mut buf).expect("frame");
    assert_eq!((info.width, info.height), (256, 192));
    assert_eq!(info.bit_depth, png::BitDepth::Sixteen);
    let mm: Vec<u16> = buf[..info.buffer_size()].chunks_exact(2).map(|c| u16::from_be_bytes([c[0], c[1]])).collect();
    let depth_m: Vec<f32> = mm.iter().map(|&v| v as f32 / 1000.0).collect();
    // The file has no intrinsics: an iPhone's nominal ones for the 1920 x 1440 image.
    let k = Intrinsics { fx: 1450.0, fy: 1450.0, cx: 960.0, cy: 720.0, width_px: 1920, height_px: 1440 };
    let frame = CameraFrame {
        timestamp_s: 1.0,
        world_from_camera: Pose::IDENTITY,
        intrinsics: k,
        tracking: TrackingState::Normal,
        depth_size: Some(DepthSize { width_px: 256, height_px: 192 }),
        depth_m,
        confidence: vec![2; 256 * 192],
    };
    (frame, mm)
}

#[test]
fn lifting_uses_the_real_depth_values() {
    let (frame, mm) = arkit_frame();
    let valid = mm.iter().filter(|&&v| v > 0).count();
    assert!(valid > 256 * 192 / 2, "a real frame is mostly valid depth");
    let k = frame.intrinsics.scaled_to(256, 192);
    for (u, v) in [(128usize, 96usize), (20, 30), (240, 170), (64, 150), (200, 40)] {
        // The 3x3 median computed here from the PNG's millimetres.
        let mut win: Vec<u16> = Vec::new();
        for dv in -1i64..=1 {
            for du in -1i64..=1 {
                let (x, y) = (u as i64 + du, v as i64 + dv);
                let m = mm[(y as usize) * 256 + x as usize];
                if m > 0 {
                    win.push(m);
                }
            }
        }
        win.sort();
        let expected_m = win[win.len() / 2] as f32 / 1000.0;
        let p = Vec2::new((u as f32 + 0.5) / 256.0, (v as f32 + 0.5) / 192.0);
        let d = median_depth_3x3(&frame, p).expect("depth there");
        assert!((d - expected_m).abs() < 1e-6, "({u},{v}): {d} vs {expected_m}");
        // A fingertip is lifted with the near quartile of the 5x5 window.
        let mut win5: Vec<u16> = Vec::new();
        for dv in -2i64..=2 {
            for du in -2i64..=2 {
                let (x, y) = (u as i64 + du, v as i64 + dv);
                if x >= 0 && y >= 0 && x < 256 && y < 192 {
                    let m = mm[(y as usize) * 256 + x as usize];
                    if m > 0 {
                        win5.push(m);
                    }
                }
            }
        }
        win5.sort();
        let near_m = win5[win5.len() / 4] as f32 / 1000.0;
        assert_eq!(touvigation::reach::hand::near_depth_5x5(&frame, p), Some(near_m));
        let tip = touvigation::reach::hand::lift_fingertip(&frame, p).expect("lifts");
        assert!((tip.z + near_m).abs() < 1e-5, "({u},{v}) tip z {}", tip.z);
        let world = lift(&frame, p).expect("lifts");
        // Camera at the origin looking down -z: the point is at that depth on the pixel's ray.
        assert!((world.z + expected_m).abs() < 1e-5, "({u},{v}) z {}", world.z);
        let back = k.project(world).expect("in front");
        assert!((back.x - (u as f32 + 0.5)).abs() < 1e-2 && (back.y - (v as f32 + 0.5)).abs() < 1e-2, "({u},{v}) -> {back:?}");
    }
    // A hand pose on the frame (Vision's bottom-left origin) lifts its fingertip to the same depth.
    let mut joints: Vec<HandJoint> = (0..21).map(|_| HandJoint { x: 0.5, y: 0.4, confidence: 0.9, name: None }).collect();
    joints[INDEX_TIP] = HandJoint { x: 0.5, y: 0.5, confidence: 0.9, name: None };
    let pose = HandPose { frame_timestamp_s: 1.0, chirality: None, origin: ImageOrigin::BottomLeft, joints };
    let centre_depth = median_depth_3x3(&frame, Vec2::new(0.5, 0.5)).expect("centre");
    match lift_hand(&pose, &frame) {
        Some(h) => {
            assert_eq!(h.point, HandPoint::IndexTip);
            assert!((h.range_m - centre_depth).abs() < 0.2 * centre_depth, "range {} vs depth {centre_depth}", h.range_m);
        }
        // Beyond an arm's reach the lift is rejected as implausible rather than used.
        None => assert!(centre_depth > touvigation::reach::hand::MAX_HAND_RANGE_M, "centre depth {centre_depth}"),
    }
}
