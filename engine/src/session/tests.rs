// Compiled only for tests (declared `#[cfg(test)] mod tests;` in the parent module, and
// gated here too): its unwrap()/expect() calls are test assertions, never in the engine.
#![cfg(test)]

use std::io::Cursor;

use super::*;
use crate::input::*;

fn frame(i: usize, with_depth: bool, exact_mm: bool) -> CameraFrame {
    let (w, h) = (8u32, 6u32);
    let depth_m: Vec<f32> = (0..w * h)
        .map(|p| if exact_mm { (1000 + p + i as u32) as f32 / 1000.0 } else { 1.0 + p as f32 * 0.123_456_7 })
        .collect();
    CameraFrame {
        timestamp_s: 100.0 + i as f64 / 60.0,
        world_from_camera: Pose { position_m: [i as f32 * 0.01, 1.2, 0.0], orientation_xyzw: [0.0, 0.0, 0.0, 1.0] },
        intrinsics: Intrinsics { fx: 1450.0, fy: 1450.0, cx: 960.0, cy: 720.0, width_px: 1920, height_px: 1440 },
        tracking: TrackingState::Normal,
        depth_size: with_depth.then_some(DepthSize { width_px: w, height_px: h }),
        depth_m: if with_depth { depth_m } else { vec![] },
        confidence: if with_depth { vec![2; (w * h) as usize] } else { vec![] },
    }
}

fn sample_inputs() -> Vec<(f64, Input)> {
    let mut v = Vec::new();
    for i in 0..12 {
        v.push((i as f64 / 60.0, Input::Frame(frame(i, i % 3 == 0, i % 2 == 0))));
        if i == 4 {
            v.push((i as f64 / 60.0, Input::UserCommand(UserCommand { text: "find the thermos cup".into(), source: CommandSource::Voice })));
            v.push((i as f64 / 60.0, Input::Steps(Steps { cumulative: 3 })));
        }
    }
    v
}

fn write(inputs: &[(f64, Input)]) -> Vec<u8> {
    let meta = SessionMeta { source: "test".into(), description: "unit".into(), ..Default::default() };
    let mut w = SessionWriter::new(Cursor::new(Vec::new()), &meta).unwrap();
    for (t, input) in inputs {
        w.write(*t, input).unwrap();
    }
    w.finish().unwrap().into_inner()
}

#[test]
fn round_trips_every_input_bit_for_bit() {
    let inputs = sample_inputs();
    let bytes = write(&inputs);
    let session = read_session(&bytes).unwrap();
    assert_eq!(session.truncated, None);
    assert!(session.skipped.is_empty(), "{:?}", session.skipped);
    assert_eq!(session.meta.source, "test");
    assert_eq!(session.inputs, inputs);
}

#[test]
fn truncated_file_replays_up_to_the_last_complete_record() {
    let inputs = sample_inputs();
    let bytes = write(&inputs);
    let full = read_session(&bytes).unwrap();
    let mut previous = 0;
    for cut in (60..bytes.len()).step_by(7) {
        let s = match read_session(&bytes[..cut]) {
            Ok(s) => s,
            Err(SessionError::NotASession(_)) => continue, // cut before the metadata record
            Err(e) => panic!("cut at {cut}: {e}"),
        };
        if s.inputs.len() < full.inputs.len() {
            let t = s.truncated.as_ref().expect("a cut file that lost inputs is reported as truncated");
            assert!(t.offset as usize <= cut);
        }
        assert!(s.inputs.len() >= previous, "more bytes never give fewer inputs");
        assert_eq!(&s.inputs[..], &full.inputs[..s.inputs.len()], "a prefix of the inputs");
        previous = s.inputs.len();
    }
    assert_eq!(previous, inputs.len(), "a cut in the summary section loses nothing");
}

#[test]
fn rejects_non_sessions_and_other_versions() {
    assert_eq!(read_session(b""), Err(SessionError::NotMcap));
    assert_eq!(read_session(b"hello world, not mcap"), Err(SessionError::NotMcap));
    // Patch the version in the metadata record.
    let bytes = write(&sample_inputs());
    let needle = b"format_version\x01\x00\x00\x001";
    let pos = bytes.windows(needle.len()).position(|w| w == needle).unwrap();
    let mut patched = bytes.clone();
    patched[pos + needle.len() - 1] = b'7';
    assert_eq!(read_session(&patched), Err(SessionError::UnsupportedVersion { found: 7, supported: FORMAT_VERSION }));
}

#[test]
fn corrupt_bytes_never_panic() {
    let bytes = write(&sample_inputs());
    let mut rng = crate::rng::Rng::new(3);
    for _ in 0..300 {
        let mut b = bytes.clone();
        for _ in 0..1 + rng.below(8) {
            let i = rng.below(b.len() as u64) as usize;
            b[i] = rng.next_u64() as u8;
        }
        let _ = read_session(&b);
    }
}

#[test]
fn writer_rejects_bad_times_and_buffer_sizes() {
    let mut w = SessionWriter::new(Cursor::new(Vec::new()), &SessionMeta::default()).unwrap();
    let steps = Input::Steps(Steps { cumulative: 1 });
    assert!(matches!(w.write(f64::NAN, &steps), Err(SessionError::BadTime { .. })));
    assert!(matches!(w.write(-1.0, &steps), Err(SessionError::BadTime { .. })));
    w.write(2.0, &steps).unwrap();
    assert!(matches!(w.write(1.0, &steps), Err(SessionError::BadTime { .. })));
    let mut f = frame(0, true, true);
    f.depth_m.pop();
    assert!(matches!(w.write(3.0, &Input::Frame(f)), Err(SessionError::BadInput(_))));
}
