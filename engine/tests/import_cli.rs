//! `touvigation import stray|record3d DIR --out session.mcap` end to end: the built binary on a
//! Stray directory around the real ARKit frame and on round-trip exports in both formats, then
//! `info` and `replay` on what it wrote, and clean failures on bad directories.
#![cfg(not(target_arch = "wasm32"))]

mod common;

use common::*;

use std::path::Path;
use std::process::{Command, Output};

use glam::{Quat, Vec3};
use touvigation::import;
use touvigation::input::{CameraFrame, DepthSize, Input, Intrinsics, Pose, TrackingState};
use touvigation::session::read_session;

const BIN: &str = env!("CARGO_BIN_EXE_touvigation");


fn run(args: &[&str]) -> Output {
    Command::new(BIN).args(args).output().unwrap_or_else(|e| panic!("cannot run {BIN}: {e}"))
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

fn import_cli(format: &str, dir: &Path, out: &Path) -> Output {
    run(&["import", format, dir.to_str().unwrap(), "--out", out.to_str().unwrap()])
}

/// Exit code 0, the expected first line, and no panic anywhere.
fn assert_imported(output: &Output, summary: &str, out: &Path) -> String {
    let (stdout, stderr) = (text(&output.stdout), text(&output.stderr));
    assert!(output.status.success(), "exit {:?}\nstdout: {stdout}\nstderr: {stderr}", output.status.code());
    assert!(!stderr.contains("panicked"), "{stderr}");
    let first = stdout.lines().next().unwrap_or_default();
    assert_eq!(first, format!("{summary} -> {}", out.display()), "stdout: {stdout}");
    stdout
}

/// The written session reads back complete, from `source`, with `frames` frames with depth.
fn assert_session(out: &Path, source: &str, frames: usize) -> Vec<(f64, Input)> {
    let session = read_session(&std::fs::read(out).unwrap()).unwrap();
    assert_eq!(session.meta.source, source);
    assert_eq!(session.truncated, None);
    assert!(session.skipped.is_empty(), "{:?}", session.skipped);
    let with_depth = session
        .inputs
        .iter()
        .filter(|(_, i)| matches!(i, Input::Frame(f) if f.depth_size.is_some() && !f.depth_m.is_empty()))
        .count();
    assert_eq!((session.inputs.len(), with_depth), (frames, frames));
    session.inputs
}

/// `info` and `replay` accept the session; `replay` prints the engine's transcript.
fn assert_info_and_replay(out: &Path, frames: usize) {
    let out_str = out.to_str().unwrap();
    let info = run(&["info", out_str]);
    let stdout = text(&info.stdout);
    assert!(info.status.success(), "{stdout}{}", text(&info.stderr));
    assert!(stdout.contains(&format!("inputs:      {frames} ({frames} frames with depth)")), "{stdout}");
    assert!(stdout.contains("truncated:   no"), "{stdout}");
    let replay = run(&["replay", out_str]);
    let transcript = text(&replay.stdout);
    assert!(replay.status.success(), "{transcript}{}", text(&replay.stderr));
    assert!(text(&replay.stderr).is_empty(), "replay warned: {}", text(&replay.stderr));
    assert!(transcript.lines().next().is_some_and(|l| l.contains("utterance")), "{transcript}");
}

/// A Stray directory around the real ARKit depth map: `frames` copies at 60 fps, no
/// confidence, no rgb.mp4 (as the reference data has neither).
fn stray_dir_with_arkit(name: &str, frames: usize) -> TempDir {
    let png = std::fs::read(ARKIT_DEPTH_PNG)
        .unwrap_or_else(|e| panic!("reference data missing: {ARKIT_DEPTH_PNG}: {e} (see shared/data/README.md)"));
    let dir = TempDir::new(name);
    let mut odometry = String::from("timestamp, frame, x, y, z, qx, qy, qz, qw\n");
    for i in 0..frames {
        dir.write(&format!("depth/{i:06}.png"), &png);
        odometry.push_str(&format!("{}, {i:06}, 0.1, 1.4, {}, 1.0, 0.0, 0.0, 0.0\n", 3021.5 + i as f64 / 60.0, -0.01 * i as f64));
    }
    dir.write("odometry.csv", odometry);
    dir.write("camera_matrix.csv", "1598.4, 0.0, 957.2\n0.0, 1598.4, 715.8\n0.0, 0.0, 1.0\n");
    dir
}

/// Hand-made frames of a walk at 30 fps: turning, moving, with holes in the depth.
fn synthetic_frames(n: usize) -> Vec<(f64, Input)> {
    let (w, h) = (32u32, 24u32);
    (0..n)
        .map(|i| {
            let t = i as f64 / 30.0;
            let rotation = Quat::from_rotation_y(0.2 * i as f32) * Quat::from_rotation_x(-0.15);
            let frame = CameraFrame {
                timestamp_s: 77.5 + t,
                world_from_camera: Pose::from_rotation_translation(rotation, Vec3::new(0.1 * i as f32, 1.3, -0.2 * i as f32)),
                intrinsics: Intrinsics { fx: 1590.0, fy: 1590.0, cx: 960.0, cy: 720.0, width_px: 1920, height_px: 1440 },
                tracking: TrackingState::Normal,
                depth_size: Some(DepthSize { width_px: w, height_px: h }),
                depth_m: (0..w * h).map(|p| if p % 13 == 0 { 0.0 } else { 0.4 + 0.01 * ((p + 3 * i as u32) % 250) as f32 }).collect(),
                confidence: (0..w * h).map(|p| (p % 3) as u8).collect(),
            };
            (t, Input::Frame(frame))
        })
        .collect()
}

#[test]
fn cli_imports_a_stray_dir_built_from_the_real_arkit_frame() {
    let dir = stray_dir_with_arkit("arkit", 4);
    let out = dir.path().join("arkit.mcap");
    let output = import_cli("stray", dir.path(), &out);
    let stdout =
        assert_imported(&output, "stray: 4 of 4 frames imported, 0 skipped, 0.050 s, depth 256x192, intrinsics for 1920x1440", &out);
    // What was assumed is said, not hidden.
    assert!(stdout.contains("note: rgb.mp4: it is absent"), "{stdout}");
    assert!(stdout.contains("note: 4 frames have no confidence map"), "{stdout}");
    let inputs = assert_session(&out, "stray", 4);
    // The session holds exactly what the library import gives.
    assert_eq!(inputs, import::stray::import(dir.path()).unwrap().inputs);
    let Input::Frame(f) = &inputs[0].1 else { panic!("not a frame") };
    assert_eq!(f.depth_m[96 * 256 + 128], 3.281, "centre pixel of the real frame, in metres");
    assert_info_and_replay(&out, 4);
    assert!(!dir.path().join("arkit.mcap.part").exists());
}

#[test]
fn cli_imports_stray_and_record3d_round_trip_exports() {
    let original = synthetic_frames(6);
    let work = TempDir::new("round-trip");
    for format in ["stray", "record3d"] {
        let export_dir = work.path().join(format!("{format}-export"));
        let summary = match format {
            "stray" => import::stray::export(&export_dir, &original),
            _ => import::record3d::export(&export_dir, &original),
        }
        .unwrap();
        assert_eq!(summary.frames_written, 6);
        let out = work.path().join(format!("{format}.mcap"));
        let output = import_cli(format, &export_dir, &out);
        let line = format!("{format}: 6 of 6 frames imported, 0 skipped, 0.167 s, depth 32x24, intrinsics for 1920x1440");
        assert_imported(&output, &line, &out);
        let inputs = assert_session(&out, format, 6);
        let library = match format {
            "stray" => import::stray::import(&export_dir),
            _ => import::record3d::import(&export_dir),
        }
        .unwrap();
        assert_eq!(inputs, library.inputs, "{format}");
        // Poses come back as exported (Stray through its OpenCV axes and back).
        for ((_, a), (_, b)) in original.iter().zip(&inputs) {
            let (Input::Frame(a), Input::Frame(b)) = (a, b) else { panic!("not frames") };
            assert_eq!(a.world_from_camera.position_m, b.world_from_camera.position_m);
            let dot = Quat::from_array(a.world_from_camera.orientation_xyzw).dot(Quat::from_array(b.world_from_camera.orientation_xyzw));
            assert!(dot.abs() > 1.0 - 1e-6, "{format}: {a:?} vs {b:?}");
        }
        assert_info_and_replay(&out, 6);
    }
}

#[test]
fn cli_lists_skipped_frames() {
    let dir = stray_dir_with_arkit("skips", 4);
    std::fs::remove_file(dir.path().join("depth/000002.png")).unwrap();
    dir.write("depth/000009.png", std::fs::read(ARKIT_DEPTH_PNG).unwrap());
    let out = dir.path().join("skips.mcap");
    let output = import_cli("stray", dir.path(), &out);
    let stdout =
        assert_imported(&output, "stray: 3 of 5 frames imported, 2 skipped, 0.050 s, depth 256x192, intrinsics for 1920x1440", &out);
    assert!(stdout.contains("  skipped 1 (missing_depth): frames 2; first: no depth map at "), "{stdout}");
    assert!(stdout.contains("  skipped 1 (no_pose): frames 9; first: a depth map without a pose"), "{stdout}");
    assert_session(&out, "stray", 3);
}

/// Non-zero exit, one clear `touvigation: import ...` line on stderr, no panic, nothing written.
fn assert_fails_cleanly(format: &str, dir: &Path, out: &Path, expect_in_message: &str) {
    let output = import_cli(format, dir, out);
    let (stdout, stderr) = (text(&output.stdout), text(&output.stderr));
    assert_eq!(output.status.code(), Some(1), "stdout: {stdout}\nstderr: {stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert!(stderr.starts_with(&format!("touvigation: import {format} ")), "{stderr}");
    assert!(stderr.contains(expect_in_message), "expected {expect_in_message:?} in {stderr}");
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    assert!(stdout.is_empty(), "{stdout}");
    let mut partial = out.as_os_str().to_os_string();
    partial.push(".part");
    assert!(!Path::new(&partial).exists(), "a partial session was left behind");
}

#[test]
fn cli_fails_cleanly_on_bad_directories() {
    let work = TempDir::new("bad");
    let out = work.path().join("out.mcap");
    assert_fails_cleanly("stray", &work.path().join("nowhere"), &out, "nowhere not found");
    assert_fails_cleanly("record3d", &work.path().join("nowhere"), &out, "nowhere not found");
    assert!(!out.exists());

    // An empty directory, a file instead of a directory, garbled contents.
    work.write("empty/.keep", "");
    assert_fails_cleanly("stray", &work.path().join("empty"), &out, "odometry.csv not found");
    assert_fails_cleanly("record3d", &work.path().join("empty"), &out, "metadata.json not found");
    work.write("file.txt", "hello");
    assert_fails_cleanly("stray", &work.path().join("file.txt"), &out, "not a directory");
    work.write("garbled/odometry.csv", "\u{0}\u{1}\u{2} not a csv\n");
    assert_fails_cleanly("stray", &work.path().join("garbled"), &out, "unsupported layout");
    work.write("garbled/metadata.json", "{\"w\": 720, \"poses\": [");
    assert_fails_cleanly("record3d", &work.path().join("garbled"), &out, "bad metadata: not JSON");
    // Rows but no usable frame.
    let arkit = stray_dir_with_arkit("no-frames", 2);
    for i in 0..2 {
        std::fs::remove_file(arkit.path().join(format!("depth/{i:06}.png"))).unwrap();
    }
    assert_fails_cleanly("stray", arkit.path(), &out, "no frame could be imported (2 read)");

    // A failed import leaves an existing file at --out as it was.
    std::fs::write(&out, b"an older session").unwrap();
    assert_fails_cleanly("stray", &work.path().join("nowhere"), &out, "not found");
    assert_eq!(std::fs::read(&out).unwrap(), b"an older session");
}

#[test]
fn cli_usage_errors_are_not_import_errors() {
    // clap's own usage errors exit with 2; a missing --out is one.
    let output = run(&["import", "stray", "/tmp"]);
    assert_eq!(output.status.code(), Some(2), "{}", text(&output.stderr));
    assert!(text(&output.stderr).contains("--out"));
    let output = run(&["import", "ply", "/tmp", "--out", "x.mcap"]);
    assert_eq!(output.status.code(), Some(2));
}

/// `touvigation map` draws any session: a Stray import built around the real ARKit frame (no
/// floor in view, so it shows the occupied voxels) and a simulated walk (the full grid).
#[test]
fn cli_maps_an_imported_real_frame_and_a_simulated_walk() {
    let dir = stray_dir_with_arkit("map-arkit", 10);
    let work = TempDir::new("map-out");
    let session = work.path().join("arkit.mcap");
    let out = run(&["import", "stray", dir.path().to_str().unwrap(), "--out", session.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let png = work.path().join("arkit.png");
    let out = run(&["map", session.to_str().unwrap(), "--png", png.to_str().unwrap()]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(stdout.contains("grid") && stdout.contains("depth frames fused"), "{stdout}");
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    let decoded = png::Decoder::new(std::io::Cursor::new(bytes)).read_info().unwrap();
    assert!(decoded.info().width > 40 && decoded.info().height > 40);

    let short = concat!(env!("CARGO_MANIFEST_DIR"), "/../fixtures/sessions/l2-short.mcap");
    let png = work.path().join("l2.png");
    let out = run(&["map", short, "--png", png.to_str().unwrap()]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(stdout.contains("floor height 0.0") && !stdout.contains("no floor"), "{stdout}");
    // A missing session is a clear error, not a panic.
    let out = run(&["map", "/nonexistent.mcap", "--png", png.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).starts_with("touvigation: "));
}
