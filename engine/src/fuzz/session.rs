//! The session reader against corrupt files: a small valid session (every input kind, depth
//! included) mutated the ways files break (bits flipped, bytes overwritten, cut anywhere,
//! ranges dropped or repeated, junk inserted, length fields set huge, two files spliced).
//!
//! Properties: reading never panics; a file it accepts yields no more inputs than it has bytes,
//! a truncation inside the file, and inputs the engine can be fed without panicking; a file cut
//! short of a complete one (a recording interrupted mid-write) yields a prefix of its inputs.

use std::io::Cursor;

use super::{Tally, Violation};
use crate::input::{
    CameraFrame, CommandSource, DepthSize, Detection, Detections, HandJoint, HandPose, Input, Intrinsics, LlmError, LlmErrorKind, LlmReply,
    Pose, SettingsPatch, Steps, TargetBox, TrackingState, UserCommand,
};
use crate::rng::Rng;
use crate::session::{read_session, SessionMeta, SessionWriter};
use crate::{Config, Engine};

/// A valid session of about 40 inputs of every kind (8 x 6 depth, so cases stay fast).
pub fn seed_session() -> Vec<u8> {
    let meta = SessionMeta { config: Config::default(), source: "fuzz".into(), description: "fuzz seed".into() };
    let mut w = match SessionWriter::new(Cursor::new(Vec::new()), &meta) {
        Ok(w) => w,
        Err(_) => return Vec::new(),
    };
    for (t, input) in seed_inputs() {
        if w.write(t, &input).is_err() {
            return Vec::new();
        }
    }
    w.finish().map(|c| c.into_inner()).unwrap_or_default()
}

fn seed_inputs() -> Vec<(f64, Input)> {
    let mut v = vec![
        (0.0, Input::Settings(SettingsPatch { llm_enabled: Some(true), ..Default::default() })),
        (0.5, Input::UserCommand(UserCommand { text: "find the thermos cup".into(), source: CommandSource::Voice })),
    ];
    for i in 0..24 {
        let t = 1.0 + i as f64 / 10.0;
        let with_depth = i % 3 == 0;
        v.push((t, Input::Frame(small_frame(100.0 + t, [0.0, 1.2, -0.05 * i as f32], with_depth))));
        if i % 6 == 2 {
            v.push((t + 0.01, Input::Detections(Detections { frame_timestamp_s: 100.0 + t, items: vec![Detection { label: "cup".into(), score: 0.8, box_norm: [0.4, 0.5, 0.45, 0.6] }] })));
        }
        if i % 8 == 5 {
            v.push((t + 0.02, Input::Steps(Steps { cumulative: i as u64 })));
        }
    }
    v.push((3.6, Input::Target(TargetBox { label: "thermos cup".into(), min_m: [0.0, 0.7, -2.0], max_m: [0.1, 0.9, -1.9] })));
    v.push((3.7, Input::HandPose(HandPose { frame_timestamp_s: 103.4, chirality: None, origin: Default::default(), joints: vec![HandJoint { x: 0.5, y: 0.5, confidence: 0.9, name: None }; 21] })));
    v.push((3.8, Input::LlmReply(LlmReply { id: 0, text: r#"{"label":"thermos cup","confidence":0.9}"#.into() })));
    v.push((3.9, Input::LlmError(LlmError { id: 1, kind: LlmErrorKind::Timeout, message: "timeout".into() })));
    v
}

/// A frame at 256 x 192 nominal intrinsics with an 8 x 6 depth map of a wall 2 m away.
pub fn small_frame(timestamp_s: f64, position_m: [f32; 3], with_depth: bool) -> CameraFrame {
    let (w, h) = (8u32, 6u32);
    CameraFrame {
        timestamp_s,
        world_from_camera: Pose { position_m, orientation_xyzw: [0.0, 0.0, 0.0, 1.0] },
        intrinsics: Intrinsics { fx: 200.0, fy: 200.0, cx: 128.0, cy: 96.0, width_px: 256, height_px: 192 },
        tracking: TrackingState::Normal,
        depth_size: with_depth.then_some(DepthSize { width_px: w, height_px: h }),
        depth_m: if with_depth { vec![2.0; (w * h) as usize] } else { Vec::new() },
        confidence: if with_depth { vec![2; (w * h) as usize] } else { Vec::new() },
    }
}

/// One way a file breaks, applied to a copy of `bytes`.
pub fn mutate(rng: &mut Rng, bytes: &[u8], other: &[u8]) -> (Vec<u8>, &'static str) {
    let mut b = bytes.to_vec();
    if b.is_empty() {
        return (b, "empty");
    }
    let at = |rng: &mut Rng, n: usize| rng.below(n.max(1) as u64) as usize;
    let kind = match rng.below(9) {
        0 => {
            for _ in 0..1 + rng.below(8) {
                let i = at(rng, b.len());
                b[i] ^= 1 << rng.below(8);
            }
            "bit_flips"
        }
        1 => {
            for _ in 0..1 + rng.below(8) {
                let i = at(rng, b.len());
                b[i] = rng.next_u64() as u8;
            }
            "bytes_set"
        }
        2 => {
            b.truncate(at(rng, b.len()));
            "cut"
        }
        3 => {
            let i = at(rng, b.len());
            let n = at(rng, (b.len() - i).min(4096));
            b.drain(i..i + n);
            "range_dropped"
        }
        4 => {
            let i = at(rng, b.len());
            let n = at(rng, (b.len() - i).min(4096));
            let copy = b[i..i + n].to_vec();
            let j = at(rng, b.len());
            b.splice(j..j, copy);
            "range_repeated"
        }
        5 => {
            let j = at(rng, b.len());
            let junk: Vec<u8> = (0..1 + rng.below(64)).map(|_| rng.next_u64() as u8).collect();
            b.splice(j..j, junk);
            "junk_inserted"
        }
        6 => {
            // A length field (8 bytes after an opcode byte, or anywhere) set huge or to just past the end.
            let i = at(rng, b.len().saturating_sub(8));
            let v: u64 = match rng.below(4) {
                0 => u64::MAX,
                1 => 1 << 40,
                2 => (b.len() - i) as u64,
                _ => rng.next_u64() >> rng.below(60),
            };
            let end = (i + 8).min(b.len());
            b[i..end].copy_from_slice(&v.to_le_bytes()[..end - i]);
            "length_set"
        }
        7 => {
            let i = at(rng, b.len());
            let j = at(rng, other.len());
            b.truncate(i);
            b.extend_from_slice(&other[j..]);
            "spliced"
        }
        _ => {
            // Several of the above at once.
            let (once, _) = mutate(rng, &b, other);
            return (mutate(rng, &once, other).0, "compound");
        }
    };
    (b, kind)
}

/// Run `cases` mutated sessions from `seed`; every `replay_every`-th accepted one is also fed to
/// a fresh engine. `before_case` is called before each case (with its bytes' length; the CLI
/// measures each case's memory from there). Returns the tally of outcomes, or the first broken
/// property.
pub fn run(seed: u64, cases: u64, replay_every: u64, mut before_case: impl FnMut(u64, usize)) -> Result<Tally, Violation> {
    let base = seed_session();
    let mut rng = Rng::new(seed);
    let mut tally = Tally::default();
    let full = read_session(&base).map_err(|e| Violation { seed, case: 0, what: format!("the seed session does not read: {e}") })?;
    for case in 0..cases {
        let (bytes, kind) = mutate(&mut rng, &base, &base);
        before_case(case, bytes.len());
        let fail = |what: String| Violation { seed, case, what: format!("{kind}: {what}") };
        let read = std::panic::catch_unwind(|| read_session(&bytes)).map_err(|_| fail("read_session panicked".into()))?;
        match read {
            Err(e) => tally.add(format!("rejected:{}", error_kind(&e))),
            Ok(s) => {
                if s.inputs.len() > bytes.len() {
                    return Err(fail(format!("{} inputs from {} bytes", s.inputs.len(), bytes.len())));
                }
                if let Some(t) = &s.truncated {
                    if t.offset as usize > bytes.len() {
                        return Err(fail(format!("truncated at {} of {} bytes", t.offset, bytes.len())));
                    }
                }
                // A plain cut (a recording interrupted mid-write) loses nothing before the cut.
                if kind == "cut" && s.inputs[..] != full.inputs[..s.inputs.len()] {
                    return Err(fail("a cut file's inputs are not a prefix of the full file's".into()));
                }
                tally.add(match (&s.truncated, s.skipped.is_empty()) {
                    (Some(_), _) => "read:truncated",
                    (None, false) => "read:skipped_records",
                    (None, true) => "read:complete",
                });
                if replay_every > 0 && case % replay_every == 0 {
                    let replay = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                        let mut e = Engine::new(s.meta.config.clone());
                        for (t, input) in s.inputs {
                            let _ = e.handle_input(t, input);
                            while e.poll_output().is_some() {}
                        }
                    }));
                    replay.map_err(|_| fail("replaying what was read panicked".into()))?;
                    tally.add("replayed");
                }
            }
        }
    }
    Ok(tally)
}

fn error_kind(e: &crate::session::SessionError) -> String {
    let d = format!("{e:?}");
    d.split(|c: char| !c.is_alphanumeric()).next().unwrap_or("other").to_string()
}
