//! Importers and exporters of Stray Scanner and Record3D captures: the real ARKit frame,
//! round trips, and malformed input (every case a typed error or a reported skip).
#![cfg(not(target_arch = "wasm32"))]

mod common;

use common::*;


use glam::{Quat, Vec3};
use touvigation::import::{self, DecodeError, ExportError, ImportError, Imported, SkipReason};
use touvigation::input::{validate_input, CameraFrame, DepthSize, Input, Intrinsics, Pose, TrackingState, ValidationState};



fn arkit_png() -> Vec<u8> {
    std::fs::read(ARKIT_DEPTH_PNG)
        .unwrap_or_else(|e| panic!("reference data missing: {ARKIT_DEPTH_PNG}: {e} (see shared/data/README.md)"))
}

const ODOMETRY_9: &str = "timestamp, frame, x, y, z, qx, qy, qz, qw";
const CAMERA_MATRIX: &str = "1598.4, 0.0, 957.2\n0.0, 1598.4, 715.8\n0.0, 0.0, 1.0\n";

/// A Stray directory around the real ARKit depth map: `frames` copies of it.
fn stray_dir_with_arkit(name: &str, frames: usize) -> TempDir {
    let dir = TempDir::new(name);
    let png = arkit_png();
    let mut odometry = format!("{ODOMETRY_9}\n");
    for i in 0..frames {
        dir.write(&format!("depth/{i:06}.png"), &png);
        // Camera looking along world -z held upright: OpenCV axes are a half turn about x.
        odometry.push_str(&format!("{}, {i:06}, 0.1, 1.4, {}, 1.0, 0.0, 0.0, 0.0\n", 5000.25 + i as f64 / 60.0, -0.01 * i as f64));
    }
    dir.write("odometry.csv", odometry);
    dir.write("camera_matrix.csv", CAMERA_MATRIX);
    dir
}

fn frames(imported: &Imported) -> Vec<(f64, &CameraFrame)> {
    imported
        .inputs
        .iter()
        .map(|(t, i)| match i {
            Input::Frame(f) => (*t, f),
            other => panic!("importer produced a {}", other.kind()),
        })
        .collect()
}

/// Every input passes validation in sequence, as the engine will see it.
fn assert_valid_sequence(inputs: &[(f64, Input)]) {
    let mut state = ValidationState::default();
    for (t_s, input) in inputs {
        validate_input(*t_s, input, &state).unwrap_or_else(|e| panic!("input at {t_s} rejected: {e}"));
        state.last_t_s = Some(*t_s);
        if let Input::Frame(f) = input {
            state.last_frame_timestamp_s = Some(f.timestamp_s);
        }
    }
    assert_eq!(inputs.first().map(|(t, _)| *t), Some(0.0), "session time starts at 0");
}

#[test]
fn stray_real_arkit_depth_decodes_plausibly() {
    let dir = stray_dir_with_arkit("arkit", 2);
    let imported = import::stray::import(dir.path()).unwrap();
    assert_valid_sequence(&imported.inputs);
    let r = &imported.report;
    assert_eq!((r.frames_read, r.frames_imported, r.skipped.len()), (2, 2, 0), "{r:?}");
    assert_eq!(r.depth_size, Some(DepthSize { width_px: 256, height_px: 192 }));
    assert_eq!(r.rgb_size_px, Some((1920, 1440)));
    assert!(r.notes.iter().any(|n| n.contains("rgb.mp4")), "the assumed colour size is reported: {:?}", r.notes);
    assert!(r.notes.iter().any(|n| n.contains("confidence")), "{:?}", r.notes);

    let frames = frames(&imported);
    let (t1, f1) = frames[1];
    assert!((t1 - 1.0 / 60.0).abs() < 1e-9);
    let (_, f) = frames[0];
    assert_eq!(f.timestamp_s, 5000.25);
    assert_eq!(f.depth_m.len(), 256 * 192);
    assert!(f.confidence.is_empty());
    assert_eq!(f.intrinsics, Intrinsics { fx: 1598.4, fy: 1598.4, cx: 957.2, cy: 715.8, width_px: 1920, height_px: 1440 });
    assert_eq!(f1.world_from_camera.position_m, [0.1, 1.4, -0.01]);

    let valid: Vec<f32> = f.depth_m.iter().copied().filter(|d| *d > 0.0).collect();
    assert!(valid.len() as f32 / f.depth_m.len() as f32 > 0.9, "most pixels have depth");
    assert!(valid.iter().all(|d| (0.1..10.0).contains(d)), "depths are room-scale metres");
    let mean = valid.iter().sum::<f32>() / valid.len() as f32;
    assert!((1.0..5.0).contains(&mean), "mean depth {mean}");
    // Values read independently from the PNG (16-bit big-endian millimetres).
    for ((x, y), mm) in [((0, 0), 3000u16), ((128, 96), 3281), ((255, 191), 1729), ((10, 150), 2174), ((200, 20), 2625)] {
        assert_eq!(f.depth_m[y * 256 + x], mm as f32 / 1000.0, "pixel ({x}, {y})");
    }

    // The OpenCV pose (half turn about x) is the identity in ARKit axes: looking along -z, y up.
    let q = Quat::from_array(f.world_from_camera.orientation_xyzw);
    assert!((q * Vec3::NEG_Z - Vec3::NEG_Z).length() < 1e-6);
    assert!((q * Vec3::Y - Vec3::Y).length() < 1e-6);
    // A pixel on the optical axis unprojects straight ahead at its depth.
    let k = f.intrinsics.scaled_to(256, 192);
    let p = k.unproject(k.cx, k.cy, 2.0);
    assert!((p - Vec3::new(0.0, 0.0, -2.0)).length() < 1e-6);
}

#[test]
fn stray_newer_layout_with_intrinsics_confidence_and_video_size() {
    let dir = TempDir::new("newer");
    let (w, h) = (8u32, 6u32);
    let header = import::stray::ODOMETRY_HEADER;
    dir.write(
        "odometry.csv",
        format!(
            "{header}\n10.0, 000000, 0, 0, 0, 1, 0, 0, 0, 1000.5, 1001.5, 640.25, 480.75, , \n\
             10.5, 000001, 1, 0, 0, 1, 0, 0, 0, , , , , , \n"
        ),
    );
    dir.write("camera_matrix.csv", "900, 0, 640\n0, 900, 480\n0, 0, 1");
    dir.write("rgb.mp4", import::mp4::minimal_mp4(1280, 960));
    dir.write("imu.csv", "timestamp, a_x, a_y, a_z, alpha_x, alpha_y, alpha_z\n10.0, 0, -9.8, 0, 0, 0, 0\n");
    let mm: Vec<u16> = (0..w * h).map(|i| 500 + i as u16).collect();
    let conf: Vec<u8> = (0..w * h).map(|i| (i % 3) as u8).collect();
    for i in 0..2 {
        dir.write(&format!("depth/{i:06}.png"), import::png_io::encode_gray16(w, h, &mm).unwrap());
        dir.write(&format!("confidence/{i:06}.png"), import::png_io::encode_gray8(w, h, &conf).unwrap());
    }
    let imported = import::stray::import(dir.path()).unwrap();
    assert_valid_sequence(&imported.inputs);
    let frames = frames(&imported);
    assert_eq!(frames.len(), 2);
    let k0 = frames[0].1.intrinsics;
    assert_eq!((k0.fx, k0.fy, k0.cx, k0.cy, k0.width_px, k0.height_px), (1000.5, 1001.5, 640.25, 480.75, 1280, 960));
    // Empty per-frame intrinsics fall back to camera_matrix.csv.
    let k1 = frames[1].1.intrinsics;
    assert_eq!((k1.fx, k1.cx), (900.0, 640.0));
    assert_eq!(frames[1].0, 0.5);
    assert_eq!(frames[0].1.confidence, conf);
    assert_eq!(frames[0].1.depth_m[3], 0.503);
    assert!(imported.report.notes.iter().any(|n| n.contains("imu.csv")));
}

fn synthetic_frames(n: usize, depth: (u32, u32), confidence: bool) -> Vec<(f64, Input)> {
    let (w, h) = depth;
    (0..n)
        .map(|i| {
            let t = i as f64 / 30.0;
            let rotation = Quat::from_rotation_y(0.3 * i as f32) * Quat::from_rotation_x(-0.1 - 0.05 * i as f32);
            let depth_m: Vec<f32> = (0..w * h)
                .map(|p| if p % 17 == 0 { 0.0 } else { 0.3 + 0.0137 * ((p + i as u32 * 7) % 300) as f32 })
                .collect();
            let frame = CameraFrame {
                timestamp_s: 812.125 + t,
                world_from_camera: Pose::from_rotation_translation(rotation, Vec3::new(0.25 * i as f32, 1.35, -0.5 * i as f32)),
                intrinsics: Intrinsics { fx: 1600.0, fy: 1601.0, cx: 955.5, cy: 721.25, width_px: 1920, height_px: 1440 },
                tracking: TrackingState::Normal,
                depth_size: Some(DepthSize { width_px: w, height_px: h }),
                confidence: if confidence { (0..w * h).map(|p| (p % 3) as u8).collect() } else { Vec::new() },
                depth_m,
            };
            (t, Input::Frame(frame))
        })
        .collect()
}

fn assert_same_rotation(a: [f32; 4], b: [f32; 4]) {
    let dot = Quat::from_array(a).dot(Quat::from_array(b)).abs();
    assert!(dot > 1.0 - 1e-6, "{a:?} vs {b:?}");
}

fn assert_round_trip(original: &[(f64, Input)], imported: &Imported, depth_tolerance: impl Fn(f32) -> f32) {
    assert_valid_sequence(&imported.inputs);
    assert_eq!(imported.inputs.len(), original.len());
    for ((t0, a), (t1, b)) in original.iter().zip(&imported.inputs) {
        let (Input::Frame(a), Input::Frame(b)) = (a, b) else { panic!("not frames") };
        assert!((t0 - t1).abs() < 1e-9, "t {t0} vs {t1}");
        assert_eq!(a.timestamp_s, b.timestamp_s);
        assert_eq!(a.world_from_camera.position_m, b.world_from_camera.position_m);
        assert_same_rotation(a.world_from_camera.orientation_xyzw, b.world_from_camera.orientation_xyzw);
        assert_eq!(a.depth_size, b.depth_size);
        let ka = a.intrinsics.scaled_to(16, 12);
        let kb = b.intrinsics.scaled_to(16, 12);
        for (x, y) in [(ka.fx, kb.fx), (ka.fy, kb.fy), (ka.cx, kb.cx), (ka.cy, kb.cy)] {
            assert!((x - y).abs() < 1e-3, "{ka:?} vs {kb:?}");
        }
        for (da, db) in a.depth_m.iter().zip(&b.depth_m) {
            assert!((da - db).abs() <= depth_tolerance(*da), "depth {da} vs {db}");
        }
    }
}

#[test]
fn stray_export_import_round_trip() {
    let original = synthetic_frames(5, (16, 12), true);
    let dir = TempDir::new("stray-rt");
    let out = dir.path().join("export");
    let mut with_extras = original.clone();
    with_extras.insert(2, (0.05, Input::Steps(touvigation::input::Steps { cumulative: 3 })));
    let summary = import::stray::export(&out, &with_extras).unwrap();
    assert_eq!((summary.frames_written, summary.inputs_ignored, summary.frames_skipped), (5, 1, 0));
    let odometry = std::fs::read_to_string(out.join("odometry.csv")).unwrap();
    assert!(odometry.starts_with(import::stray::ODOMETRY_HEADER));
    let imported = import::stray::import(&out).unwrap();
    assert_round_trip(&original, &imported, |_| 0.0005 + 1e-6);
    for ((_, a), (_, b)) in original.iter().zip(&imported.inputs) {
        let (Input::Frame(a), Input::Frame(b)) = (a, b) else { panic!() };
        assert_eq!(a.confidence, b.confidence);
        // Missing depth stays missing.
        assert_eq!(a.depth_m.iter().filter(|d| **d == 0.0).count(), b.depth_m.iter().filter(|d| **d == 0.0).count());
    }
    // Exporting over an existing export is refused.
    assert!(matches!(import::stray::export(&out, &original), Err(ExportError::NotEmpty { .. })));
}

#[test]
fn record3d_export_import_round_trip() {
    let original = synthetic_frames(4, (12, 16), false);
    let dir = TempDir::new("r3d-rt");
    let out = dir.path().join("export");
    let summary = import::record3d::export(&out, &original).unwrap();
    assert_eq!(summary.frames_written, 4);
    let meta: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("metadata.json")).unwrap()).unwrap();
    assert_eq!(meta["K"][6].as_f64(), Some(955.5), "K is column-major");
    let imported = import::record3d::import(&out).unwrap();
    // float16 keeps 11 significant bits.
    assert_round_trip(&original, &imported, |d| d * 1.0 / 1024.0);
    assert!(imported.report.skipped.is_empty());
}

#[test]
fn nothing_to_export_is_an_error() {
    let dir = TempDir::new("empty-export");
    let steps = vec![(0.0, Input::Steps(touvigation::input::Steps { cumulative: 0 }))];
    assert_eq!(import::stray::export(&dir.path().join("a"), &steps), Err(ExportError::NoFrames));
    assert_eq!(import::record3d::export(&dir.path().join("b"), &[]), Err(ExportError::NoFrames));
}

fn skip_codes(imported: &Imported) -> Vec<(Option<u64>, &'static str)> {
    imported.report.skipped.iter().map(|s| (s.frame, s.reason.code())).collect()
}

#[test]
fn stray_missing_files_are_typed_errors() {
    let dir = stray_dir_with_arkit("missing", 1);
    std::fs::remove_file(dir.path().join("camera_matrix.csv")).unwrap();
    assert!(matches!(import::stray::import(dir.path()), Err(ImportError::Missing { .. })));
    std::fs::remove_file(dir.path().join("odometry.csv")).unwrap();
    let err = import::stray::import(dir.path()).unwrap_err();
    assert!(matches!(&err, ImportError::Missing { path } if path.ends_with("odometry.csv")), "{err}");
    assert!(matches!(import::stray::import(&dir.path().join("nowhere")), Err(ImportError::Missing { .. })));
}

#[test]
fn stray_bad_rows_bad_pngs_and_mismatched_counts_are_reported_skips() {
    let dir = stray_dir_with_arkit("bad", 3);
    let png16 = arkit_png();
    let mut odometry = format!("{ODOMETRY_9}\n");
    odometry.push_str("1.00, 000000, 0, 0, 0, 1, 0, 0, 0\n"); // good
    odometry.push_str("1.01, 000001, 0, 0\n"); // short row
    odometry.push_str("1.02, 000002, NaN, 0, 0, 1, 0, 0, 0\n"); // NaN
    odometry.push_str("1.03, 000003, 0, 0, 0, 1, 0, 0, 0\n"); // 8-bit depth PNG
    odometry.push_str("1.04, 000004, 0, 0, 0, 1, 0, 0, 0\n"); // truncated PNG
    odometry.push_str("0.99, 000005, 0, 0, 0, 1, 0, 0, 0\n"); // time goes backwards
    odometry.push_str("1.06, 000006, 0, 0, 0, 1, 0, 0, 0\n"); // no depth file
    odometry.push_str("1.07, 000000, 0, 0, 0, 1, 0, 0, 0\n"); // frame number again
    odometry.push_str("1.08, 000008, 0, 0, 0, 3, 0, 0, 0\n"); // quaternion norm 3
    odometry.push_str("1.09, 000009, 0, 0, 0, 1, 0, 0, 0\n"); // good
    dir.write("odometry.csv", odometry);
    dir.write("depth/000003.png", import::png_io::encode_gray8(256, 192, &vec![7u8; 256 * 192]).unwrap());
    dir.write("depth/000004.png", &png16[..png16.len() / 2]);
    dir.write("depth/000005.png", &png16);
    dir.write("depth/000008.png", &png16);
    dir.write("depth/000009.png", &png16);
    dir.write("depth/000042.png", &png16); // no odometry row
    dir.write("confidence/000000.png", b"not a png at all");

    let imported = import::stray::import(dir.path()).unwrap();
    assert_valid_sequence(&imported.inputs);
    let r = &imported.report;
    assert_eq!(r.frames_imported, 2, "{:#?}", r.skipped);
    assert_eq!(r.frames_read, 11);
    assert_eq!(
        skip_codes(&imported),
        vec![
            (Some(1), "bad_record"),
            (Some(2), "bad_record"),
            (Some(3), "bad_depth"),
            (Some(4), "bad_depth"),
            (Some(5), "timestamp_not_increasing"),
            (Some(6), "missing_depth"),
            (Some(0), "duplicate_frame"),
            (Some(8), "rejected"),
            (Some(42), "no_pose"),
        ]
    );
    let reason = |frame: u64| &r.skipped.iter().find(|s| s.frame == Some(frame)).unwrap().reason;
    assert!(matches!(reason(3), SkipReason::BadDepth { error: DecodeError::WrongPixelFormat { .. }, .. }));
    assert!(matches!(reason(4), SkipReason::BadDepth { error: DecodeError::Png(_), .. }));
    assert!(reason(2).to_string().contains("line 4"), "{}", reason(2));
    assert_eq!(r.skip_counts()["bad_record"], 2);
    assert!(r.notes.iter().any(|n| n.contains("confidence maps unusable")), "{:?}", r.notes);
    let times: Vec<f64> = imported.inputs.iter().map(|(t, _)| *t).collect();
    assert!((times[1] - 0.09).abs() < 1e-9);
    assert_eq!(r.first_timestamp_s, Some(1.0));
}

#[test]
fn stray_with_no_usable_frame_is_an_error() {
    let dir = stray_dir_with_arkit("none", 1);
    std::fs::remove_file(dir.path().join("depth/000000.png")).unwrap();
    match import::stray::import(dir.path()) {
        Err(ImportError::NoFrames { read: 1, first_skip: Some(s) }) => assert!(s.contains("no depth map"), "{s}"),
        other => panic!("{other:?}"),
    }
    dir.write("odometry.csv", "0.1, 0.2, 0.3, 0, 0, 0, 1\n");
    assert!(matches!(import::stray::import(dir.path()), Err(ImportError::UnsupportedLayout { .. })));
    dir.write("odometry.csv", "");
    assert!(matches!(import::stray::import(dir.path()), Err(ImportError::UnsupportedLayout { .. })));
    dir.write("odometry.csv", [0xff, 0xfe, 0x00]);
    assert!(matches!(import::stray::import(dir.path()), Err(ImportError::Io { .. })));
}

#[test]
fn stray_hostile_camera_matrix_is_a_typed_error() {
    let dir = stray_dir_with_arkit("badk", 1);
    for bad in ["", "1, 2, 3", "nan, 0, 1\n0, 1, 1\n0, 0, 1", "1, 0, 1\n0, 1, 1\n1, 1, 1", "a, b, c\n0, 1, 1\n0, 0, 1"] {
        dir.write("camera_matrix.csv", bad);
        assert!(matches!(import::stray::import(dir.path()), Err(ImportError::CameraMatrix { .. })), "{bad:?}");
    }
}

/// A Record3D directory with `poses` poses and EXR depth for the listed frame indices.
fn record3d_dir(name: &str, poses: usize, with_depth: &[usize]) -> TempDir {
    let dir = TempDir::new(name);
    let pose_list: Vec<serde_json::Value> =
        (0..poses).map(|i| serde_json::json!([0.0, 0.0, 0.0, 1.0, 0.1 * i as f64, 1.2, 0.0])).collect();
    let meta = serde_json::json!({
        "w": 720, "h": 960, "dw": 6, "dh": 8, "fps": 60.0,
        "K": [600.0, 0.0, 0.0, 0.0, 600.0, 0.0, 360.0, 480.0, 1.0],
        "poses": pose_list, "initPose": [0, 0, 0, 1, 0, 0, 0], "cameraType": 1
    });
    dir.write("metadata.json", meta.to_string());
    let depth: Vec<f32> = (0..48).map(|p| 0.5 + p as f32 * 0.01).collect();
    for &i in with_depth {
        dir.write(&format!("depth/{i}.exr"), import::exr_io::encode_depth(6, 8, &depth, i % 2 == 0).unwrap());
        dir.write(&format!("rgb/{i}.jpg"), b"\xff\xd8\xff");
    }
    dir
}

#[test]
fn record3d_imports_float16_and_float32_and_reports_missing_frames() {
    let dir = record3d_dir("r3d-missing", 5, &[0, 1, 3, 7]);
    let imported = import::record3d::import(dir.path()).unwrap();
    assert_valid_sequence(&imported.inputs);
    assert_eq!(skip_codes(&imported), vec![(Some(2), "missing_depth"), (Some(4), "missing_depth"), (Some(7), "no_pose")]);
    let r = &imported.report;
    assert_eq!((r.frames_read, r.frames_imported), (6, 3));
    assert_eq!(r.rgb_size_px, Some((720, 960)));
    assert!(r.notes.iter().any(|n| n.contains("JPG")), "{:?}", r.notes);
    let frames = frames(&imported);
    let (t, f) = frames[2];
    assert!((t - 3.0 / 60.0).abs() < 1e-12, "times from fps: {t}");
    assert_eq!(f.world_from_camera.position_m, [0.3, 1.2, 0.0]);
    assert_eq!(f.intrinsics, Intrinsics { fx: 600.0, fy: 600.0, cx: 360.0, cy: 480.0, width_px: 720, height_px: 960 });
    assert_eq!(f.depth_size, Some(DepthSize { width_px: 6, height_px: 8 }));
    // Frames 1 and 3 are float32 (exact), frame 0 float16.
    let expected = 0.5 + 10.0f32 * 0.01;
    assert_eq!(frames[1].1.depth_m[10], expected);
    assert!((frames[0].1.depth_m[10] - expected).abs() < expected / 1024.0);
}

#[test]
fn record3d_truncated_exr_wrong_size_and_bad_poses_are_skips() {
    let dir = record3d_dir("r3d-bad", 4, &[0, 1, 2, 3]);
    let good = std::fs::read(dir.path().join("depth/1.exr")).unwrap();
    dir.write("depth/1.exr", &good[..good.len() / 2]);
    dir.write("depth/2.exr", import::exr_io::encode_depth(8, 6, &[1.0; 48], false).unwrap());
    let mut meta: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.path().join("metadata.json")).unwrap()).unwrap();
    meta["poses"][3] = serde_json::json!([0.0, 0.0, 1.0]);
    dir.write("metadata.json", meta.to_string());
    let imported = import::record3d::import(dir.path()).unwrap();
    assert_eq!(skip_codes(&imported), vec![(Some(1), "bad_depth"), (Some(2), "depth_size_mismatch"), (Some(3), "bad_record")]);
    let reason = &imported.report.skipped[0].reason;
    assert!(matches!(reason, SkipReason::BadDepth { error: DecodeError::Exr(_), .. }), "{reason}");
}

#[test]
fn record3d_malformed_metadata_is_a_typed_error() {
    let dir = record3d_dir("r3d-meta", 1, &[0]);
    for bad in ["", "{\"w\": 720", "{\"w\": 720, \"h\": 960, \"fps\": 60, \"poses\": []}", "null"] {
        dir.write("metadata.json", bad);
        assert!(matches!(import::record3d::import(dir.path()), Err(ImportError::Metadata { .. })), "{bad:?}");
    }
    std::fs::remove_file(dir.path().join("metadata.json")).unwrap();
    assert!(matches!(import::record3d::import(dir.path()), Err(ImportError::Missing { .. })));
}

#[test]
fn unpacked_r3d_and_npy_depth_are_unsupported_layouts() {
    let dir = record3d_dir("r3d-lzfse", 1, &[]);
    dir.write("depth/0.depth", [0x62, 0x76, 0x78, 0x32]);
    let err = import::record3d::import(dir.path()).unwrap_err();
    assert!(matches!(&err, ImportError::UnsupportedLayout { detail, .. } if detail.contains("LZFSE")), "{err}");
    let dir = stray_dir_with_arkit("npy", 1);
    std::fs::remove_file(dir.path().join("depth/000000.png")).unwrap();
    dir.write("depth/000000.npy", b"\x93NUMPY");
    let err = import::stray::import(dir.path()).unwrap_err();
    assert!(matches!(&err, ImportError::UnsupportedLayout { detail, .. } if detail.contains(".npy")), "{err}");
}

#[test]
fn streaming_import_stops_when_the_consumer_refuses() {
    let dir = stray_dir_with_arkit("sink", 3);
    let mut taken = 0;
    let mut sink = |_t: f64, _input: Input| {
        taken += 1;
        if taken == 2 {
            Err("disk full".to_string())
        } else {
            Ok(())
        }
    };
    let err = import::stray::import_each(dir.path(), &mut sink).unwrap_err();
    assert!(matches!(err, ImportError::Sink { ref detail, .. } if detail == "disk full"), "{err}");
    assert_eq!(taken, 2);
}

#[test]
fn imported_inputs_survive_a_session_file() {
    use touvigation::session::{read_session, SessionMeta, SessionWriter};
    let dir = stray_dir_with_arkit("session", 3);
    let imported = import::stray::import(dir.path()).unwrap();
    let meta = SessionMeta { source: import::stray::FORMAT.into(), ..SessionMeta::default() };
    let mut writer = SessionWriter::new(std::io::Cursor::new(Vec::new()), &meta).unwrap();
    for (t_s, input) in &imported.inputs {
        writer.write(*t_s, input).unwrap();
    }
    let bytes = writer.finish().unwrap().into_inner();
    let session = read_session(&bytes).unwrap();
    assert_eq!(session.meta.source, "stray");
    assert_eq!(session.inputs, imported.inputs);
}

/// Statistics of a depth map's valid (positive, finite) pixels.
struct DepthStats {
    valid_fraction: f64,
    min_m: f32,
    max_m: f32,
    median_m: f32,
    p05_m: f32,
    p95_m: f32,
    mean_m: f64,
}

fn depth_stats(depth_m: &[f32]) -> DepthStats {
    let mut valid: Vec<f32> = depth_m.iter().copied().filter(|d| d.is_finite() && *d > 0.0).collect();
    valid.sort_by(f32::total_cmp);
    DepthStats {
        valid_fraction: valid.len() as f64 / depth_m.len() as f64,
        min_m: valid[0],
        max_m: valid[valid.len() - 1],
        median_m: valid[valid.len() / 2],
        p05_m: valid[valid.len() * 5 / 100],
        p95_m: valid[valid.len() * 95 / 100],
        mean_m: valid.iter().map(|d| *d as f64).sum::<f64>() / valid.len() as f64,
    }
}

/// The numbers quoted in docs/importers.md ("Verified on the real frame").
#[test]
fn arkit_frame_depth_statistics() {
    let dir = stray_dir_with_arkit("stats", 1);
    let imported = import::stray::import(dir.path()).unwrap();
    let (_, f) = frames(&imported)[0];
    let s = depth_stats(&f.depth_m);
    println!(
        "arkit frame: valid {:.4}, min {} m, p5 {} m, median {} m, p95 {} m, max {} m, mean {:.4} m",
        s.valid_fraction, s.min_m, s.p05_m, s.median_m, s.p95_m, s.max_m, s.mean_m
    );
    // ARKit's smoothed sceneDepth has no holes; the PNG holds whole millimetres.
    assert_eq!(s.valid_fraction, 1.0);
    assert_eq!((s.min_m, s.p05_m, s.median_m, s.p95_m, s.max_m), (1.566, 1.802, 2.654, 3.287, 3.512));
    assert!((s.mean_m - 2.6013).abs() < 1e-4, "mean {}", s.mean_m);
    assert!(f.depth_m.iter().all(|d| (d * 1000.0 - (d * 1000.0).round()).abs() < 1e-3));
}

// ---- Malformed and hostile input: a typed error or a reported skip, never a panic. ----

/// CRC-32 (IEEE) as PNG chunks need it, so a test can forge a header that a decoder accepts.
fn crc32(bytes: &[u8]) -> u32 {
    let mut crc = 0xffff_ffffu32;
    for &b in bytes {
        crc ^= b as u32;
        for _ in 0..8 {
            crc = if crc & 1 == 1 { (crc >> 1) ^ 0xedb8_8320 } else { crc >> 1 };
        }
    }
    !crc
}

/// A valid small 16-bit PNG whose IHDR (with a correct CRC) declares `width` x `height`.
fn png_declaring(width: u32, height: u32) -> Vec<u8> {
    let mut png = import::png_io::encode_gray16(4, 4, &[1000; 16]).unwrap();
    assert_eq!(&png[12..16], b"IHDR");
    png[16..20].copy_from_slice(&width.to_be_bytes());
    png[20..24].copy_from_slice(&height.to_be_bytes());
    let crc = crc32(&png[12..29]);
    png[29..33].copy_from_slice(&crc.to_be_bytes());
    png
}

#[test]
fn png_with_a_huge_declared_size_is_refused_before_allocating() {
    for (w, h) in [(65_535, 65_535), (2048, 1024), (u32::MAX / 2, 2), (0, 192)] {
        let err = import::png_io::decode_gray16(&png_declaring(w, h)).unwrap_err();
        // The png crate itself refuses a zero or over-2^31 dimension; anything else is ours.
        assert!(matches!(err, DecodeError::BadSize { .. } | DecodeError::Png(_)), "{w}x{h}: {err:?}");
    }
    assert!(matches!(import::png_io::decode_gray16(&png_declaring(2048, 1024)), Err(DecodeError::BadSize { .. })));
    // In an import it is one skipped frame.
    let dir = stray_dir_with_arkit("huge-png", 2);
    dir.write("depth/000001.png", png_declaring(60_000, 40_000));
    let imported = import::stray::import(dir.path()).unwrap();
    assert_eq!(skip_codes(&imported), vec![(Some(1), "bad_depth")]);
}

#[test]
fn exr_with_a_huge_declared_size_is_an_error() {
    let mut exr = import::exr_io::encode_depth(4, 4, &[1.0; 16], false).unwrap();
    let key = b"dataWindow\0box2i\0";
    let at = exr.windows(key.len()).position(|w| w == key).expect("dataWindow attribute") + key.len() + 4;
    // xMax, yMax of the data window.
    exr[at + 8..at + 12].copy_from_slice(&99_999i32.to_le_bytes());
    exr[at + 12..at + 16].copy_from_slice(&99_999i32.to_le_bytes());
    let err = import::exr_io::decode_depth(&exr).unwrap_err();
    assert!(matches!(err, DecodeError::BadSize { .. } | DecodeError::Exr(_)), "{err:?}");
    // Cut at every length: each is an error, none a panic (or a contained one).
    let good = import::exr_io::encode_depth(6, 8, &[2.0; 48], true).unwrap();
    for cut in 0..good.len() {
        assert!(import::exr_io::decode_depth(&good[..cut]).is_err(), "cut at {cut}");
    }
}

#[test]
fn png_cut_at_every_length_is_an_error() {
    let good = import::png_io::encode_gray16(8, 6, &(0..48).map(|i| 500 + i * 37).collect::<Vec<u16>>()).unwrap();
    // Up to the 12-byte IEND chunk: once all image data is there a missing IEND is harmless.
    for cut in 0..good.len() - 12 {
        assert!(import::png_io::decode_gray16(&good[..cut]).is_err(), "cut at {cut}");
    }
    // Flipping bytes anywhere gives an error or a decoded image, never a panic.
    for at in 0..good.len() {
        let mut bad = good.clone();
        bad[at] ^= 0x5a;
        let _ = import::png_io::decode_gray16(&bad);
    }
    let real = arkit_png();
    assert!(import::png_io::decode_gray16(&real[..real.len() - 20]).is_err());
}

#[test]
fn stray_depth_of_another_size_empty_or_oversized_files_are_skips() {
    let dir = stray_dir_with_arkit("sizes", 5);
    // Another size than the first frame's 256x192.
    dir.write("depth/000001.png", import::png_io::encode_gray16(192, 256, &vec![1500; 256 * 192]).unwrap());
    dir.write("depth/000002.png", b"");
    // Larger than any depth map file we read (sparse, so it costs no disk).
    let big = std::fs::File::create(dir.path().join("depth/000003.png")).unwrap();
    big.set_len(65 * 1024 * 1024).unwrap();
    drop(big);
    let imported = import::stray::import(dir.path()).unwrap();
    assert_valid_sequence(&imported.inputs);
    assert_eq!(
        skip_codes(&imported),
        vec![(Some(1), "depth_size_mismatch"), (Some(2), "bad_depth"), (Some(3), "bad_depth")]
    );
    let reason = &imported.report.skipped[2].reason;
    assert!(matches!(reason, SkipReason::BadDepth { error: DecodeError::Read(_), .. }), "{reason}");
    assert!(reason.to_string().contains("more than"), "{reason}");
    assert_eq!(imported.report.frames_imported, 2);
}

#[test]
fn stray_duplicate_and_backward_timestamps_are_skips() {
    let dir = stray_dir_with_arkit("dup-t", 6);
    let rows = [
        "10.0, 000000, 0, 0, 0, 1, 0, 0, 0",
        "10.0, 000001, 0, 0, 0, 1, 0, 0, 0", // same timestamp as the previous frame
        "10.1, 000002, 0, 0, 0, 1, 0, 0, 0",
        "10.05, 000003, 0, 0, 0, 1, 0, 0, 0", // backwards
        "inf, 000004, 0, 0, 0, 1, 0, 0, 0",  // not finite
        "10.2, 000005, 0, 0, 0, 1, 0, 0, 0",
    ];
    dir.write("odometry.csv", format!("{ODOMETRY_9}\n{}\n", rows.join("\n")));
    let imported = import::stray::import(dir.path()).unwrap();
    assert_valid_sequence(&imported.inputs);
    assert_eq!(
        skip_codes(&imported),
        vec![(Some(1), "timestamp_not_increasing"), (Some(3), "timestamp_not_increasing"), (Some(4), "bad_record")]
    );
    let times: Vec<f64> = imported.inputs.iter().map(|(t, _)| *t).collect();
    assert_eq!(times.len(), 3);
    assert!((times[2] - 0.2).abs() < 1e-9, "{times:?}");
}

#[test]
fn stray_garbled_odometry_is_a_typed_error_or_skips() {
    let dir = stray_dir_with_arkit("garbled", 3);
    // A header that names none of our columns.
    for text in ["a;b;c;d\n1;2;3;4\n", "\u{0}\u{1}\u{2}garbage\n", "timestamp frame x y z qx qy qz qw\n1 0 0 0 0 1 0 0 0\n"] {
        dir.write("odometry.csv", text);
        let err = import::stray::import(dir.path()).unwrap_err();
        assert!(matches!(err, ImportError::UnsupportedLayout { .. }), "{text:?}: {err}");
    }
    // A good header, then rows that are garbage: each row is a skip; nothing left is an error.
    dir.write(
        "odometry.csv",
        format!("{ODOMETRY_9}\n\"1.0\", \"000000\", 0, 0, 0, 1, 0, 0, 0\n1.1, 000001, 0, 0, 0, 1, 0, 0, zero\n,,,,,,,,\n1.2, -2, 0, 0, 0, 1, 0, 0, 0\n1.3, 99999999999999999999999, 0, 0, 0, 1, 0, 0, 0\n"),
    );
    match import::stray::import(dir.path()) {
        // 5 rows, plus depth maps 0 and 2 that no readable row claims.
        Err(ImportError::NoFrames { read: 7, first_skip: Some(s) }) => assert!(s.contains("line 2"), "{s}"),
        other => panic!("{other:?}"),
    }
    // Only a header: the three depth maps have no pose, nothing to import.
    dir.write("odometry.csv", format!("{ODOMETRY_9}\n"));
    match import::stray::import(dir.path()) {
        Err(ImportError::NoFrames { read: 3, first_skip: Some(s) }) => assert!(s.contains("without a pose"), "{s}"),
        other => panic!("{other:?}"),
    }
    // A good row among garbage is imported, the rest listed.
    dir.write("odometry.csv", format!("{ODOMETRY_9}\n1.0, 000000, 0, 0\n\u{7f}\u{7f}\n1.2, 000002, 0, 1.5, 0, 1, 0, 0, 0\n"));
    let imported = import::stray::import(dir.path()).unwrap();
    assert_eq!(skip_codes(&imported), vec![(Some(0), "bad_record"), (None, "bad_record"), (Some(1), "no_pose")]);
    assert_eq!(imported.report.frames_imported, 1);
}

#[test]
fn stray_garbled_camera_matrix_and_not_a_directory_are_typed_errors() {
    let dir = stray_dir_with_arkit("garbled-k", 1);
    for bad in ["1, 0, 1\n0, 1, 1\n0, 0, 1\n0, 0, 1", "1e39, 0, 1\n0, 1, 1\n0, 0, 1", "\u{feff}\u{0}", "1,,0\n0,1,1\n0,0,1"] {
        dir.write("camera_matrix.csv", bad);
        assert!(matches!(import::stray::import(dir.path()), Err(ImportError::CameraMatrix { .. })), "{bad:?}");
    }
    let err = import::stray::import(&dir.path().join("odometry.csv")).unwrap_err();
    assert!(matches!(&err, ImportError::Io { detail, .. } if detail.contains("not a directory")), "{err}");
    let err = import::record3d::import(&dir.path().join("nowhere")).unwrap_err();
    assert!(matches!(&err, ImportError::Missing { path } if path.ends_with("nowhere")), "{err}");
}

fn write_record3d_metadata(dir: &TempDir, edit: impl FnOnce(&mut serde_json::Value)) {
    let mut meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("metadata.json")).unwrap()).unwrap();
    edit(&mut meta);
    dir.write("metadata.json", meta.to_string());
}

#[test]
fn record3d_nan_negative_and_empty_depth_are_holes_not_errors() {
    let dir = record3d_dir("r3d-nan", 3, &[0, 1, 2]);
    let mut depth: Vec<f32> = (0..48).map(|p| 0.5 + p as f32 * 0.01).collect();
    depth[0] = f32::NAN;
    depth[1] = -1.0;
    depth[2] = f32::INFINITY;
    depth[3] = f32::NEG_INFINITY;
    dir.write("depth/1.exr", import::exr_io::encode_depth(6, 8, &depth, false).unwrap());
    dir.write("depth/2.exr", import::exr_io::encode_depth(6, 8, &[f32::NAN; 48], true).unwrap());
    let imported = import::record3d::import(dir.path()).unwrap();
    assert_valid_sequence(&imported.inputs);
    assert!(imported.report.skipped.is_empty(), "{:?}", imported.report.skipped);
    let frames = frames(&imported);
    assert_eq!(&frames[1].1.depth_m[..5], &[0.0, 0.0, 0.0, 0.0, 0.54]);
    assert!(frames[2].1.depth_m.iter().all(|d| *d == 0.0));
    assert!(imported.report.notes.iter().any(|n| n.contains("1 imported frames have no valid depth pixel")), "{:?}", imported.report.notes);
}

#[test]
fn record3d_duplicate_and_backward_frame_timestamps_are_skips() {
    let dir = record3d_dir("r3d-times", 5, &[0, 1, 2, 3, 4]);
    write_record3d_metadata(&dir, |m| m["frameTimestamps"] = serde_json::json!([5.0, 5.0, 5.1, 4.0, 5.2]));
    let imported = import::record3d::import(dir.path()).unwrap();
    assert_valid_sequence(&imported.inputs);
    assert_eq!(skip_codes(&imported), vec![(Some(1), "timestamp_not_increasing"), (Some(3), "timestamp_not_increasing")]);
    assert!((imported.report.duration_s() - 0.2).abs() < 1e-9);
    // A list of the wrong length or with a non-number falls back to fps, with a note.
    write_record3d_metadata(&dir, |m| m["frameTimestamps"] = serde_json::json!([1.0, "x", 2.0, 3.0, 4.0]));
    let imported = import::record3d::import(dir.path()).unwrap();
    assert!(imported.report.skipped.is_empty());
    assert!(imported.report.notes.iter().any(|n| n.contains("using fps")), "{:?}", imported.report.notes);
}

#[test]
fn record3d_garbled_or_hostile_metadata_is_a_typed_error() {
    let dir = record3d_dir("r3d-garbled", 2, &[0, 1]);
    let deep = format!("{}{}", "[".repeat(100_000), "]".repeat(100_000));
    for bad in [
        deep.as_str(),
        "\u{0}\u{1}binary",
        r#"{"w": "720", "h": 960, "fps": 60, "K": [1,0,0,0,1,0,1,1,1], "poses": []}"#,
        r#"{"w": 1e12, "h": 960, "fps": 60, "K": [1,0,0,0,1,0,1,1,1], "poses": []}"#,
        r#"{"w": 720, "h": 960, "fps": 60, "K": "identity", "poses": []}"#,
        r#"{"w": 720, "h": 960, "fps": -60, "K": [1,0,0,0,1,0,1,1,1], "poses": []}"#,
        r#"{"w": 720, "h": 960, "fps": 60, "K": [1,0,0,0,1,0,1,1,1], "poses": {"0": [0,0,0,1,0,0,0]}}"#,
    ] {
        dir.write("metadata.json", bad);
        let err = import::record3d::import(dir.path()).unwrap_err();
        assert!(matches!(err, ImportError::Metadata { .. }), "{}: {err}", &bad[..bad.len().min(40)]);
    }
}

#[test]
fn record3d_bad_poses_intrinsics_and_declared_sizes_are_skips_or_notes() {
    let dir = record3d_dir("r3d-poses", 6, &[0, 1, 2, 3, 4, 5]);
    write_record3d_metadata(&dir, |m| {
        m["poses"][1] = serde_json::json!(["a", 0, 0, 1, 0, 0, 0]);
        m["poses"][2] = serde_json::json!([0, 0, 0, 1, 0, 0, 0, 9]);
        m["poses"][3] = serde_json::json!([0, 0, 0, 7, 0, 0, 0]); // quaternion norm 7
        m["poses"][4] = serde_json::json!([0, 0, 0, 1, 1e30, 0, 0]); // off the map
        m["perFrameIntrinsicCoeffs"] = serde_json::json!([
            [600, 600, 360, 480], [600, 600, 360, 480], [600, 600, 360, 480],
            [600, 600, 360, 480], [600, 600, 360, 480], [600, 600, 5000, 480]
        ]);
        m["dw"] = serde_json::json!(1e15);
    });
    let imported = import::record3d::import(dir.path()).unwrap();
    assert_valid_sequence(&imported.inputs);
    assert_eq!(
        skip_codes(&imported),
        vec![(Some(1), "bad_record"), (Some(2), "bad_record"), (Some(3), "rejected"), (Some(4), "rejected"), (Some(5), "rejected")]
    );
    assert!(imported.report.notes.iter().any(|n| n.contains("`dw`/`dh` unusable")), "{:?}", imported.report.notes);
}
