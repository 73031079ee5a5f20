//! The grounding stage through the engine: synthetic frames from a camera at the origin looking
//! down -z, depth from upright boxes, detector boxes from their projections.
// Compiled only for tests (declared `#[cfg(test)] mod tests;` in the parent module, and
// gated here too): its unwrap()/expect() calls are test assertions, never in the engine.
#![cfg(test)]

use glam::Vec3;

use super::extract::tests::{frame_with_boxes, image_box};
use crate::input::{Detection, Detections, Input, LlmError, LlmErrorKind, LlmReply, SettingsPatch, UserCommand};
use crate::output::{Output, ReleaseReason, Stage};
use crate::{Config, Engine};

/// A thermos-sized box 2.5 m ahead, slightly left, and a paper cup beside it.
const THERMOS: (Vec3, Vec3) = (Vec3::new(-0.20, -0.35, -2.5), Vec3::new(0.037, 0.10, 0.037));
const PAPER_CUP: (Vec3, Vec3) = (Vec3::new(0.05, -0.39, -2.5), Vec3::new(0.04, 0.06, 0.04));

struct Rig {
    engine: Engine,
    t_s: f64,
    outputs: Vec<(f64, Output)>,
}

impl Rig {
    fn new(llm: bool) -> Rig {
        let mut engine = Engine::new(Config::default());
        let _ = engine.handle_input(0.0, Input::Settings(SettingsPatch { llm_enabled: Some(llm), ..SettingsPatch::default() }));
        let mut rig = Rig { engine, t_s: 0.0, outputs: Vec::new() };
        rig.drain();
        rig
    }

    fn drain(&mut self) {
        while let Some(e) = self.engine.poll_output() {
            self.outputs.push((e.t_s, e.output));
        }
    }

    fn say(&mut self, text: &str) {
        let _ = self.engine.handle_input(self.t_s, Input::UserCommand(UserCommand { text: text.into(), source: Default::default() }));
        self.drain();
    }

    /// One 10 Hz frame with depth of `scene` and detector boxes `(label, score, object)`.
    fn frame(&mut self, scene: &[(Vec3, Vec3)], boxes: &[(&str, f32, (Vec3, Vec3))]) {
        self.frame_in(5.0, scene, boxes);
    }

    /// As `frame`, in a room whose far wall is `wall_m` ahead.
    fn frame_in(&mut self, wall_m: f32, scene: &[(Vec3, Vec3)], boxes: &[(&str, f32, (Vec3, Vec3))]) {
        self.t_s += 0.1;
        let mut f = frame_with_boxes(wall_m, scene);
        f.timestamp_s = 100.0 + self.t_s;
        let ts = f.timestamp_s;
        let _ = self.engine.handle_input(self.t_s, Input::Frame(f));
        let items = boxes.iter().map(|(label, score, (c, h))| Detection { label: label.to_string(), score: *score, box_norm: image_box(*c, *h) }).collect();
        let _ = self.engine.handle_input(self.t_s, Input::Detections(Detections { frame_timestamp_s: ts, items }));
        while let Some(at) = self.engine.next_timeout().filter(|at| *at <= self.t_s) {
            self.engine.handle_timeout(at);
        }
        self.drain();
    }

    fn requests(&self) -> Vec<crate::ground::LlmRequest> {
        self.outputs.iter().filter_map(|(_, o)| if let Output::LlmRequest(r) = o { Some(r.clone()) } else { None }).collect()
    }

    fn spoken(&self) -> Vec<String> {
        self.outputs.iter().filter_map(|(_, o)| if let Output::Utterance(u) = o { Some(u.text.clone()) } else { None }).collect()
    }

    fn locks(&self) -> Vec<crate::output::TargetLock> {
        self.outputs.iter().filter_map(|(_, o)| if let Output::TargetLocked(l) = o { Some(l.clone()) } else { None }).collect()
    }

    fn cancelled(&self) -> Vec<u64> {
        self.outputs.iter().filter_map(|(_, o)| if let Output::LlmCancel { id } = o { Some(*id) } else { None }).collect()
    }

    fn answer(&mut self, id: u64, label: &str, confidence: f32) {
        let text = serde_json::json!({
            "label": label, "confidence": confidence, "material": "steel", "shape": "cylinder", "texture": "smooth",
            "size": "20 cm", "tactile_features": [], "sits_on": "table", "nearby_objects": []
        })
        .to_string();
        let _ = self.engine.handle_input(self.t_s, Input::LlmReply(LlmReply { id, text }));
        self.drain();
    }
}

/// The LLM on, `command` said, the thermos seen 8 times with the detector calling it `label`:
/// the candidate's three requests are out.
fn candidate(command: &str, label: &str) -> (Rig, Vec<crate::ground::LlmRequest>) {
    let mut rig = Rig::new(true);
    rig.say(command);
    for _ in 0..8 {
        rig.frame(&[THERMOS], &[(label, 0.8, THERMOS)]);
    }
    let requests = rig.requests();
    assert_eq!(requests.len(), 3, "{requests:?}");
    (rig, requests)
}

fn both() -> Vec<(Vec3, Vec3)> {
    vec![THERMOS, PAPER_CUP]
}

#[test]
fn a_second_object_inside_an_entity_grown_over_both_becomes_its_own_entity() {
    // A steel water bottle 0.25 m right of the thermos, and an entity whose measured box has
    // grown over both (here: measured on one wider thing first). Then each gets its own box.
    // The study's thermos beside a steel water bottle on a sofa seat never became an entity:
    // its boxes fell inside the bottle's, which another box had taken, and were dropped.
    const BOTTLE: (Vec3, Vec3) = (Vec3::new(0.05, -0.35, -2.5), Vec3::new(0.035, 0.105, 0.035));
    let over_both = (Vec3::new(-0.06, -0.35, -2.5), Vec3::new(0.12, 0.105, 0.04));
    let mut rig = Rig::new(false);
    for _ in 0..15 {
        rig.frame(&[over_both], &[("bottle", 0.6, over_both)]);
    }
    assert_eq!(rig.engine.ground().entities().len(), 1);
    for _ in 0..7 {
        rig.frame(&[THERMOS, BOTTLE], &[("bottle", 0.8, BOTTLE), ("cup", 0.7, THERMOS)]);
    }
    let entities = rig.engine.ground().entities();
    assert_eq!(entities.len(), 2, "{entities:?}");
    let own = entities.iter().filter(|e| e.hits == 7 && (e.centre_m.x - THERMOS.0.x).abs() < 0.05 || e.hits == 7 && (e.centre_m.x - BOTTLE.0.x).abs() < 0.05).count();
    assert_eq!(own, 1, "one of the two has its own entity from its first box: {entities:?}");
    // And the entity grown over both keeps the other's box only: the two do not overlap (else
    // each would be taken for the other placed twice, and neither locked).
    assert!(entities.iter().all(|e| e.size_m().0 < 0.12), "{entities:?}");
    assert!(crate::ground::associate::overlap_3d(&entities[0], &entities[1]) < 0.01, "{entities:?}");
    // One object boxed twice under two labels (the boxes overlap) is still one entity.
    let mut rig = Rig::new(false);
    for k in 0..15 {
        let twice = [("cup", 0.8, THERMOS), ("bottle", 0.5, (THERMOS.0, THERMOS.1 * 1.1))];
        rig.frame(&[THERMOS], &twice[..if k < 5 { 1 } else { 2 }]);
    }
    assert_eq!(rig.engine.ground().entities().len(), 1, "{:?}", rig.engine.ground().entities());
}

#[test]
fn two_cups_side_by_side_are_two_entities() {
    let mut rig = Rig::new(false);
    for _ in 0..10 {
        rig.frame(&both(), &[("cup", 0.8, THERMOS), ("cup", 0.7, PAPER_CUP)]);
    }
    let entities = rig.engine.ground().entities();
    assert_eq!(entities.len(), 2, "{entities:?}");
    assert!(entities.iter().all(|e| e.hits == 10));
    let mut heights: Vec<f32> = entities.iter().map(|e| e.size_m().1).collect();
    heights.sort_by(f32::total_cmp);
    assert!((heights[0] - 0.12).abs() < 0.05 && (heights[1] - 0.20).abs() < 0.05, "{heights:?}");
}

#[test]
fn with_the_llm_three_agreeing_answers_lock_the_target_and_it_is_announced() {
    let mut rig = Rig::new(true);
    rig.say("find the thermos cup");
    for _ in 0..8 {
        rig.frame(&both(), &[("cup", 0.8, THERMOS), ("cup", 0.7, PAPER_CUP)]);
    }
    let requests = rig.requests();
    // Three requests per candidate, with different views.
    let thermos_id = rig.engine.ground().entities().iter().find(|e| e.size_m().1 > 0.16).map(|e| e.id).expect("thermos entity");
    let for_thermos: Vec<_> = requests.iter().filter(|r| r.entity_id == thermos_id).collect();
    assert_eq!(for_thermos.len(), 3, "{requests:?}");
    let (a, b, c) = (&for_thermos[0], &for_thermos[1], &for_thermos[2]);
    assert!(a.views.iter().all(|v| b.views.iter().chain(&c.views).all(|w| w.frame_timestamp_s != v.frame_timestamp_s)));
    let tall: f32 = a.prompt.split(" m tall").next().and_then(|head| head.rsplit(' ').next()).and_then(|n| n.parse().ok()).unwrap_or(0.0);
    assert!((tall - 0.2).abs() < 0.04, "{}", a.prompt);
    assert!(a.prompt.contains("thermos cup"));
    assert!(rig.locks().is_empty(), "no lock before the LLM answered");
    // The paper cup is rejected, the thermos confirmed.
    for r in requests.iter().filter(|r| r.entity_id != thermos_id) {
        rig.answer(r.id, "paper cup", 0.9);
    }
    rig.answer(a.id, "thermos cup", 0.9);
    rig.answer(b.id, "stainless steel thermos", 0.85);
    assert!(rig.locks().is_empty(), "two answers are not enough");
    rig.answer(c.id, "thermos", 0.8);
    let locks = rig.locks();
    assert_eq!(locks.len(), 1);
    assert!(locks[0].certain);
    assert_eq!(locks[0].entity_id, Some(thermos_id));
    let centre = (Vec3::from_array(locks[0].min_m) + Vec3::from_array(locks[0].max_m)) * 0.5;
    assert!(centre.distance(THERMOS.0) < 0.06, "locked at {centre:?}");
    assert_eq!(rig.engine.stage(), Stage::Walking);
    rig.frame(&both(), &[]);
    rig.frame(&both(), &[]);
    let spoken = rig.spoken().join(" | ");
    assert!(spoken.contains("Thermos cup found, on a table, straight ahead, about "), "{spoken}");
    assert!(!spoken.contains("less certain"), "{spoken}");
}

#[test]
fn disagreeing_answers_ask_again_and_a_wrong_object_is_rejected() {
    let (mut rig, first) = candidate("find the thermos", "bottle");
    rig.answer(first[0].id, "thermos cup", 0.9);
    rig.answer(first[1].id, "water bottle", 0.9);
    rig.answer(first[2].id, "water bottle", 0.9);
    assert!(rig.locks().is_empty());
    for _ in 0..3 {
        rig.frame(&[THERMOS], &[("bottle", 0.8, THERMOS)]);
    }
    let all = rig.requests();
    assert_eq!(all.len(), 4, "two against one is not decided: a fourth opinion");
    rig.answer(all[3].id, "water bottle", 0.9);
    assert!(rig.locks().is_empty());
    for _ in 0..100 {
        rig.frame(&[THERMOS], &[("bottle", 0.8, THERMOS)]);
    }
    assert_eq!(rig.requests().len(), 4, "a rejected entity is not asked about again");
    let spoken = rig.spoken().join(" | ");
    assert!(spoken.contains("I may see the thermos. Checking."), "{spoken}");
    assert!(spoken.contains("That is a water bottle, not the thermos"), "{spoken}");
    assert_eq!(rig.engine.stage(), Stage::Searching);
}

#[test]
fn late_invalid_and_failed_answers_never_lock_and_offline_takes_over_with_a_warning() {
    let (mut rig, r) = candidate("find the thermos cup", "cup");
    // An answer for a request that does not exist is dropped.
    rig.answer(999, "thermos cup", 1.0);
    assert!(rig.locks().is_empty());
    assert_eq!(rig.engine.ground().counts().llm_late, 1);
    // Not JSON: an error and a warning, never a guess.
    let _ = rig.engine.handle_input(rig.t_s, Input::LlmReply(LlmReply { id: r[0].id, text: "It is a thermos cup.".into() }));
    rig.drain();
    assert!(rig.outputs.iter().any(|(_, o)| matches!(o, Output::Warning(w) if w.code == "llm_reply_invalid")));
    assert!(rig.locks().is_empty());
    let _ = rig.engine.handle_input(rig.t_s, Input::LlmError(LlmError { id: r[1].id, kind: LlmErrorKind::Http, message: "500".into() }));
    rig.drain();
    // Two failures for this entity: it is judged offline, locked, and the user is told it is less certain.
    for _ in 0..12 {
        rig.frame(&[THERMOS], &[("cup", 0.8, THERMOS)]);
    }
    let locks = rig.locks();
    assert_eq!(locks.len(), 1, "{:?}", rig.spoken());
    assert!(!locks[0].certain);
    assert!(rig.spoken().iter().any(|s| s.contains("less certain")), "{:?}", rig.spoken());
}

#[test]
fn unanswered_requests_time_out_and_are_cancelled() {
    let (mut rig, r) = candidate("find the thermos cup", "cup");
    let deadline = rig.engine.ground().next_deadline_s().expect("a deadline");
    assert!(deadline > rig.t_s + 10.0, "the host's own timeout and retry come first");
    // Keep the camera on the scene without boxes until past the deadline.
    let steps = ((deadline - rig.t_s) / 0.1).ceil() as usize + 1;
    for _ in 0..steps {
        rig.frame(&[THERMOS], &[]);
    }
    let cancelled = rig.cancelled();
    assert!(r.iter().all(|q| cancelled.contains(&q.id)), "{cancelled:?}");
    // A reply after the deadline is dropped.
    rig.answer(r[0].id, "thermos cup", 0.9);
    assert!(rig.locks().is_empty());
}

#[test]
fn offline_needs_more_evidence_and_rejects_implausible_sizes() {
    let mut rig = Rig::new(false);
    rig.say("find the thermos cup");
    // The paper cup is 12 cm tall: not a thermos, whatever the detector says.
    for _ in 0..20 {
        rig.frame(&[PAPER_CUP], &[("cup", 0.9, PAPER_CUP)]);
    }
    assert!(rig.locks().is_empty());
    assert!(rig.requests().is_empty(), "no LLM requests offline");
    let mut rig = Rig::new(false);
    let _ = rig.engine.handle_input(0.0, Input::Settings(SettingsPatch { language: Some(crate::Language::Mandarin), ..SettingsPatch::default() }));
    rig.say("帮我找保温杯");
    for i in 0..20 {
        rig.frame(&[THERMOS], &[("cup", 0.9, THERMOS)]);
        if i < 9 {
            assert!(rig.locks().is_empty(), "locked after {} frames", i + 1);
        }
    }
    let locks = rig.locks();
    assert_eq!(locks.len(), 1);
    assert_eq!(locks[0].label, "保温杯");
    assert!(rig.spoken().iter().any(|s| s.contains("找到保温杯了") && s.contains("不太确定")), "{:?}", rig.spoken());
}

#[test]
fn a_target_that_is_no_longer_there_is_released_and_searched_again() {
    let mut rig = Rig::new(false);
    rig.say("find the thermos cup");
    for _ in 0..20 {
        rig.frame(&[THERMOS], &[("cup", 0.9, THERMOS)]);
    }
    assert_eq!(rig.locks().len(), 1);
    // Seen without detections it stays locked: no detector is needed once locked.
    for _ in 0..20 {
        rig.frame(&[THERMOS], &[]);
    }
    assert!(rig.engine.target().is_some());
    // Occluded by a hand: still locked.
    let hand = (Vec3::new(-0.2, -0.35, -1.0), Vec3::new(0.2, 0.2, 0.02));
    for _ in 0..20 {
        rig.frame(&[THERMOS, hand], &[]);
    }
    assert!(rig.engine.target().is_some());
    // Gone: the depth camera sees the wall through its box.
    for _ in 0..20 {
        rig.frame(&[], &[]);
    }
    assert!(rig.engine.target().is_none());
    assert!(rig.outputs.iter().any(|(_, o)| matches!(o, Output::TargetReleased { reason: ReleaseReason::Contradicted })));
    assert_eq!(rig.engine.stage(), Stage::Searching);
    assert!(rig.spoken().iter().any(|s| s.contains("no longer where it was")), "{:?}", rig.spoken());
}

#[test]
fn what_is_around_me_names_the_nearest_things_by_clock_and_steps() {
    let mut rig = Rig::new(false);
    rig.say("what is around me");
    assert!(rig.spoken().iter().any(|s| s.contains("not recognised anything")), "{:?}", rig.spoken());
    for _ in 0..6 {
        rig.frame(&both(), &[("cup", 0.8, THERMOS), ("cup", 0.7, PAPER_CUP)]);
    }
    rig.say("what's around me?");
    rig.frame(&both(), &[]);
    let spoken = rig.spoken();
    let last = spoken.last().cloned().unwrap_or_default();
    assert!(last.starts_with("Around you: a cup straight ahead, 4 steps; a cup straight ahead, "), "{last}");
    assert_eq!(last.matches("a cup").count(), 2, "{last}");
}

#[test]
fn a_new_request_cancels_requests_in_flight() {
    let (mut rig, r) = candidate("find the thermos cup", "cup");
    rig.say("stop");
    let cancelled = rig.cancelled();
    assert_eq!(cancelled.len(), 3);
    rig.answer(r[0].id, "thermos cup", 0.9);
    rig.answer(r[1].id, "thermos cup", 0.9);
    assert!(rig.locks().is_empty(), "answers to cancelled requests are dropped");
}

#[test]
fn random_boxes_answers_and_commands_never_panic_and_stay_bounded() {
    let mut rng = crate::rng::Rng::fork(7, "ground-chaos");
    let mut rig = Rig::new(true);
    let commands = ["find the thermos cup", "帮我找保温杯", "what is around me", "stop", "find my keys", "where is the red widget"];
    for i in 0..400 {
        if i % 37 == 0 {
            let c = commands[rng.below(commands.len() as u64) as usize];
            rig.say(c);
        }
        let n = rng.below(60) as usize;
        let mut items = Vec::new();
        for _ in 0..n {
            let (x0, y0) = (rng.range(0.0, 1.0) as f32, rng.range(0.0, 1.0) as f32);
            let (x1, y1) = ((x0 + rng.range(0.0, 0.5) as f32).min(1.0), (y0 + rng.range(0.0, 0.5) as f32).min(1.0));
            let label = ["cup", "bottle", "chair", "vase", "", "tv"][rng.below(6) as usize];
            items.push(Detection { label: label.into(), score: rng.range(0.0, 1.0) as f32, box_norm: [x0, y0, x1, y1] });
        }
        rig.t_s += 0.1;
        let mut f = frame_with_boxes(rng.range(0.5, 7.0) as f32, &[THERMOS, PAPER_CUP]);
        f.timestamp_s = 100.0 + rig.t_s;
        let ts = f.timestamp_s;
        let _ = rig.engine.handle_input(rig.t_s, Input::Frame(f));
        // Detections for frames that exist, that are too old, and from the future.
        let frame_ts = ts + [0.0, -5.0, 3.0][rng.below(3) as usize];
        let _ = rig.engine.handle_input(rig.t_s, Input::Detections(Detections { frame_timestamp_s: frame_ts, items }));
        if i % 5 == 0 {
            let id = rng.below(40);
            let text = ["{}", "null", "{\"label\":\"cup\"}", "thermos", ""][rng.below(5) as usize].to_string();
            let _ = rig.engine.handle_input(rig.t_s, Input::LlmReply(LlmReply { id, text }));
            let _ = rig.engine.handle_input(rig.t_s, Input::LlmError(LlmError { id: rng.below(40), kind: LlmErrorKind::Timeout, message: String::new() }));
        }
        for r in rig.requests().iter().filter(|r| r.id % 3 == 0) {
            rig.answer(r.id, "thermos cup", 0.9);
        }
        rig.engine.handle_timeout(rig.t_s);
        rig.drain();
        assert!(rig.engine.ground().entities().len() <= super::stage::MAX_ENTITIES);
        assert!(rig.engine.ground().snapshot().llm_in_flight <= super::stage::MAX_IN_FLIGHT);
    }
}

#[test]
fn a_thermos_beyond_the_depths_range_becomes_a_far_lead_not_an_entity() {
    // 9 m ahead and 1 m left: the detector sees it, the LiDAR (to 6 m for objects) does not.
    let far: (Vec3, Vec3) = (Vec3::new(-1.0, -0.3, -9.0), Vec3::new(0.037, 0.10, 0.037));
    let mut rig = Rig::new(true);
    rig.say("find my thermos");
    assert!(rig.engine.ground().far_leads().is_empty());
    for k in 0..6 {
        rig.frame_in(12.0, &[far], &[("bottle", 0.5, far)]);
        let leads = rig.engine.ground().far_leads();
        // One or two boxes may be the detector's false positives: not yet a lead.
        assert_eq!(leads.is_empty(), k + 1 < super::sighting::MIN_LEAD_HITS as usize, "after {} boxes: {leads:?}", k + 1);
    }
    let leads = rig.engine.ground().far_leads();
    assert_eq!(leads.len(), 1, "{leads:?}");
    // The bearing is exact; the range is the size prior's guess (the thermos prior is wide).
    let lead = leads[0];
    assert!((lead.x / lead.y - (-1.0 / -9.0)).abs() < 0.02, "on the bearing: {lead}");
    assert!((5.0..13.0).contains(&-lead.y), "a range guess of the right order: {lead}");
    assert!(rig.engine.ground().entities().is_empty(), "nothing placed");
    // Its boxes are large enough for a glimpse: asked about quietly, once at a time, the
    // request naming it as seen from afar; an answer naming the thermos locks nothing.
    let [glimpse] = &rig.requests()[..] else {
        panic!("one glimpse request: {:?}", rig.requests());
    };
    assert!(glimpse.prompt.contains("seen only from afar"), "{}", glimpse.prompt);
    assert!(!glimpse.views.is_empty() && glimpse.views.len() <= 3);
    assert!(!rig.engine.ground().checking(), "a glimpse does not hold the user");
    assert!(rig.engine.ground().named_far_lead(glam::Vec2::ZERO, 2.0, &[]).is_none(), "not named yet");
    rig.answer(glimpse.id, "thermos cup", 0.9);
    assert!(rig.locks().is_empty(), "a lead is never locked from afar");
    assert!(rig.engine.ground().entities().is_empty());
    assert!(rig.engine.ground().leads(glam::Vec2::ZERO, 2.0).contains(&lead), "the search walks toward it");
    // Named the thermos: the search heads there at once, from anywhere but beside it.
    let named = rig.engine.ground().named_far_lead(glam::Vec2::ZERO, 2.0, &[]);
    assert_eq!(named.map(|(_, at)| at), Some(lead));
    assert_eq!(named.map(|(id, _)| id), Some(glimpse.entity_id), "the id its request named");
    assert!(rig.engine.ground().named_far_lead(lead, 2.0, &[]).is_none(), "not from beside it");
    assert!(rig.engine.ground().named_far_lead(glam::Vec2::ZERO, 2.0, &[glimpse.entity_id]).is_none(), "not one headed for already");
    // A chair there is not what was asked for, and a new request forgets the lead.
    rig.say("find my keys");
    assert!(rig.engine.ground().far_leads().is_empty());
    for _ in 0..4 {
        rig.frame_in(12.0, &[far], &[("chair", 0.5, far)]);
    }
    assert!(rig.engine.ground().far_leads().is_empty());
}

#[test]
fn a_far_lead_is_glimpsed_once_its_boxes_are_large_enough_and_the_answers_only_order_the_leads() {
    // Two thermos-sized things beyond the depth's reach: 9 m ahead on the right (boxes 2.2 %
    // of the image side) and 12 m ahead on the left (1.7 %: too small for a guess).
    let near: (Vec3, Vec3) = (Vec3::new(1.5, -0.3, -9.0), Vec3::new(0.037, 0.10, 0.037));
    let small: (Vec3, Vec3) = (Vec3::new(-1.5, -0.3, -12.0), Vec3::new(0.037, 0.10, 0.037));
    let (scene, boxes) = ([near, small], [("bottle", 0.5, near), ("bottle", 0.5, small)]);
    let mut rig = Rig::new(true);
    rig.say("find my thermos");
    for _ in 0..6 {
        rig.frame_in(14.0, &scene, &boxes);
    }
    assert_eq!(rig.engine.ground().far_leads().len(), 2, "{:?}", rig.engine.ground().far_leads());
    // Which side each lead is on, in the order the search would walk to them.
    let order = |rig: &Rig| -> Vec<bool> { rig.engine.ground().leads(glam::Vec2::ZERO, 0.0).iter().map(|p| p.x > 0.0).collect() };
    let asked = rig.requests();
    assert_eq!(asked.len(), 1, "one glimpse, of the lead whose boxes are large enough: {asked:?}");
    assert!(asked[0].entity_min_m[0] > 0.0 && asked[0].prompt.contains("seen only from afar"), "{:?}", asked[0]);
    assert_eq!(order(&rig), vec![true, false], "nearest first");
    rig.answer(asked[0].id, "paper cup", 0.9);
    assert_eq!(order(&rig), vec![false, true], "named something else: walked to last");
    assert!(rig.engine.ground().named_far_lead(glam::Vec2::ZERO, 2.0, &[]).is_none());
    // A second glimpse from new views; then no more.
    for _ in 0..10 {
        rig.frame_in(14.0, &scene, &boxes);
    }
    let all = rig.requests();
    assert_eq!(all.len(), 2, "{all:?}");
    assert!(all[1].views.iter().all(|v| !asked[0].views.contains(v)), "new views");
    rig.answer(all[1].id, "thermos cup", 0.9);
    assert_eq!(order(&rig), vec![true, false], "one answer each way: nearest first again");
    assert!(rig.engine.ground().named_far_lead(glam::Vec2::ZERO, 2.0, &[]).is_none(), "undecided is not named");
    for _ in 0..20 {
        rig.frame_in(14.0, &scene, &boxes);
    }
    assert_eq!(rig.requests().len(), 2, "two glimpses a lead");
    assert!(rig.locks().is_empty() && rig.engine.ground().entities().is_empty());
    let said = rig.spoken();
    assert!(said.iter().all(|s| !s.contains("Checking") && !s.contains("not the thermos")), "the user hears nothing of glimpses: {said:?}");
}

#[test]
fn a_far_lead_whose_glimpses_fail_is_asked_twice_in_all() {
    let far: (Vec3, Vec3) = (Vec3::new(1.5, -0.3, -9.0), Vec3::new(0.037, 0.10, 0.037));
    let mut rig = Rig::new(true);
    rig.say("find my thermos");
    for round in 0..3 {
        for _ in 0..10 {
            rig.frame_in(14.0, &[far], &[("bottle", 0.5, far)]);
        }
        let asked = rig.requests();
        assert_eq!(asked.len(), (round + 1).min(2), "round {round}: {asked:?}");
        if let Some(last) = asked.last().filter(|_| round < 2) {
            let err = LlmError { id: last.id, kind: LlmErrorKind::Timeout, message: "timed out".into() };
            let _ = rig.engine.handle_input(rig.t_s, Input::LlmError(err));
            rig.drain();
        }
    }
    assert_eq!(rig.engine.ground().far_leads().len(), 1, "still a lead, walked to as an unanswered one");
}

#[test]
fn a_far_leads_request_in_flight_is_cancelled_when_an_entity_placed_on_its_ray_takes_over() {
    let size = Vec3::new(0.037, 0.10, 0.037);
    // 7.5 m ahead, beyond the depth's 6 m.
    let far: (Vec3, Vec3) = (Vec3::new(1.25, -0.3, -7.5), size);
    let mut rig = Rig::new(true);
    rig.say("find my thermos");
    for _ in 0..6 {
        rig.frame_in(14.0, &[far], &[("bottle", 0.5, far)]);
    }
    let [asked] = &rig.requests()[..] else {
        panic!("one glimpse request: {:?}", rig.requests());
    };
    assert!(rig.cancelled().is_empty());
    // On the same bearing, 5.7 m away: the depth places it, and the entity explains the lead.
    let placed: (Vec3, Vec3) = (Vec3::new(0.95, -0.3, -5.7), size);
    for _ in 0..6 {
        rig.frame_in(14.0, &[placed], &[("bottle", 0.5, placed)]);
    }
    assert!(rig.engine.ground().far_leads().is_empty(), "{:?}", rig.engine.ground().far_leads());
    assert_eq!(rig.cancelled(), vec![asked.id], "the lead's request, and only it");
}

#[test]
fn a_box_the_depth_places_is_an_entity_and_no_far_lead() {
    let mut rig = Rig::new(true);
    rig.say("find my thermos");
    for _ in 0..6 {
        rig.frame(&[THERMOS], &[("bottle", 0.6, THERMOS)]);
    }
    assert_eq!(rig.engine.ground().entities().len(), 1);
    assert!(rig.engine.ground().far_leads().is_empty());
}

#[test]
fn leads_come_nearest_first_and_what_the_llm_or_a_close_look_ruled_out_comes_last_or_not_at_all() {
    // A paper cup 3 m ahead (too far to know it is too short), a steel bottle 3.5 m ahead
    // (right), a thermos glimpsed 9 m away (left), and a mug 2 m ahead (left) too short for a
    // thermos, seen close enough to know.
    let paper_cup: (Vec3, Vec3) = (PAPER_CUP.0 - Vec3::Z * 0.5, PAPER_CUP.1);
    let bottle: (Vec3, Vec3) = (Vec3::new(0.6, -0.3, -3.5), Vec3::new(0.035, 0.11, 0.035));
    let far: (Vec3, Vec3) = (Vec3::new(-1.0, -0.3, -9.0), Vec3::new(0.037, 0.10, 0.037));
    let mug: (Vec3, Vec3) = (Vec3::new(-0.5, -0.4, -2.0), Vec3::new(0.045, 0.04, 0.045));
    let scene = [paper_cup, bottle, far, mug];
    let boxes = [("cup", 0.6, paper_cup), ("bottle", 0.6, bottle), ("bottle", 0.5, far), ("cup", 0.6, mug)];
    let mut rig = Rig::new(true);
    rig.say("find my thermos");
    for _ in 0..8 {
        rig.frame_in(12.0, &scene, &boxes);
    }
    let ground = rig.engine.ground();
    let placed_at = |z: f32| ground.entities().iter().find(|e| (e.centre_m.z - z).abs() < 0.2).map(|e| glam::Vec2::new(e.centre_m.x, e.centre_m.z));
    let (Some(cup), Some(steel)) = (placed_at(-3.0), placed_at(-3.5)) else {
        panic!("the cup and the bottle are placed: {:?}", ground.entities());
    };
    assert!(placed_at(-2.0).is_some(), "the mug is placed too");
    let [glimpse] = ground.far_leads()[..] else {
        panic!("one far lead: {:?}", ground.far_leads());
    };
    assert_eq!(ground.leads(glam::Vec2::ZERO, 0.0), vec![cup, steel, glimpse], "nearest first; no mug");
    // The LLM calls the bottle a water bottle: it is still a lead (one answer may be wrong),
    // but the last one.
    // (The far thermos is glimpsed too: its requests are told apart by where they are.)
    let at_bottle = |r: &crate::ground::LlmRequest| (-3.8..-3.2).contains(&((r.entity_min_m[2] + r.entity_max_m[2]) / 2.0));
    let bottle_request = rig.requests().into_iter().find(|r| at_bottle(r)).expect("the bottle is checked");
    rig.answer(bottle_request.id, "steel water bottle", 0.9);
    assert_eq!(rig.engine.ground().leads(glam::Vec2::ZERO, 0.0), vec![cup, glimpse, steel]);
    // Leads nearer than asked for are left out.
    assert_eq!(rig.engine.ground().leads(glam::Vec2::ZERO, 3.2), vec![glimpse, steel]);
    // Two more answers call the bottle the thermos: named the wanted thing by most answers but
    // not locked (three answers, not enough agreement), it is the first lead, nearest or not.
    for _ in 0..8 {
        rig.frame_in(12.0, &scene, &boxes);
    }
    let answered = bottle_request.id;
    let more: Vec<u64> = rig.requests().iter().filter(|r| r.id != answered && at_bottle(r)).map(|r| r.id).collect();
    assert!(more.len() >= 2, "the bottle's other requests: {more:?}");
    for id in more.iter().take(2) {
        rig.answer(*id, "thermos cup", 0.9);
    }
    assert!(rig.locks().is_empty(), "two against one is not a lock");
    let glimpse = rig.engine.ground().far_leads()[0];
    assert_eq!(rig.engine.ground().leads(glam::Vec2::ZERO, 0.0), vec![steel, cup, glimpse]);
    // Named the wanted thing and undecided, it is where to look from closer once no answer
    // about it is awaited; nearer than the distance asked, it is not.
    assert!(rig.engine.ground().checking(), "a fourth answer is asked for");
    assert_eq!(rig.engine.ground().named_undecided(glam::Vec2::ZERO, 1.6, 6.0), None, "an answer is awaited");
    let answered = [answered, more[0], more[1]];
    let outstanding: Vec<u64> = rig.requests().iter().filter(|r| !answered.contains(&r.id) && at_bottle(r)).map(|r| r.id).collect();
    for id in &outstanding {
        rig.answer(*id, "thermos cup", 0.9);
    }
    assert!(rig.locks().is_empty(), "{:?}", rig.locks());
    let ground = rig.engine.ground();
    assert_eq!(ground.named_undecided(glam::Vec2::ZERO, 1.6, 6.0), Some(steel));
    assert_eq!(ground.named_undecided(glam::Vec2::ZERO, 3.6, 6.0), None, "the bottle is 3.5 m away");
    assert_eq!(ground.named_undecided(steel + glam::Vec2::new(0.0, 7.0), 1.6, 6.0), None, "and 7 m from there");
}

#[test]
fn a_far_cup_of_the_wrong_height_is_asked_about_quietly_and_its_answers_only_order_the_leads() {
    // A mug 3 m ahead: too short for a thermos, but measured from too far to be sure.
    // A steel bottle 3.5 m ahead (right), of a thermos's size.
    let paper_cup: (Vec3, Vec3) = (Vec3::new(0.05, -0.4, -3.0), Vec3::new(0.045, 0.04, 0.045));
    let bottle: (Vec3, Vec3) = (Vec3::new(0.6, -0.3, -3.5), Vec3::new(0.035, 0.11, 0.035));
    let scene = [paper_cup, bottle];
    let boxes = [("cup", 0.6, paper_cup), ("bottle", 0.6, bottle)];
    let mut rig = Rig::new(true);
    rig.say("find my thermos");
    let said_before = rig.spoken().len();
    let cup_requests = |rig: &Rig| -> Vec<u64> { rig.requests().iter().filter(|r| ((r.entity_min_m[2] + r.entity_max_m[2]) / 2.0 + 3.0).abs() < 0.2).map(|r| r.id).collect() };
    for _ in 0..10 {
        rig.frame(&scene, &boxes);
    }
    let ground = rig.engine.ground();
    let placed_at = |z: f32| ground.entities().iter().find(|e| (e.centre_m.z - z).abs() < 0.2).map(|e| glam::Vec2::new(e.centre_m.x, e.centre_m.z));
    let (Some(cup), Some(steel)) = (placed_at(-3.0), placed_at(-3.5)) else {
        panic!("the cup and the bottle are placed: {:?}", ground.entities());
    };
    let first = cup_requests(&rig);
    assert_eq!(first.len(), 1, "one glimpse at a time: {:?}", rig.requests());
    rig.answer(first[0], "paper cup", 0.9);
    let ground = rig.engine.ground();
    assert!(ground.entities().iter().all(|e| e.status != super::entity::EntityStatus::Rejected), "a glimpse rules nothing out");
    assert_eq!(ground.leads(glam::Vec2::ZERO, 0.0), vec![steel, cup], "but the cup is walked to last");
    // A second glimpse with new views, never a third; and glimpses naming the thermos lock nothing.
    for _ in 0..12 {
        rig.frame(&scene, &boxes);
    }
    let all = cup_requests(&rig);
    assert_eq!(all.len(), 2, "{all:?}");
    rig.answer(all[1], "thermos cup", 0.9);
    for _ in 0..12 {
        rig.frame(&scene, &boxes);
    }
    assert_eq!(cup_requests(&rig).len(), 2);
    assert!(rig.locks().is_empty());
    // Without clear answers, the glimpses are even: the cup ranks with the unanswered bottle.
    assert_eq!(rig.engine.ground().leads(glam::Vec2::ZERO, 0.0), vec![cup, steel]);
    // The bottle is a candidate the user hears about; of the cup, nothing is said.
    for _ in 0..30 {
        rig.frame(&scene, &boxes);
    }
    let spoken = rig.spoken();
    assert_eq!(spoken[said_before..].iter().filter(|s| s.contains("Checking")).count(), 1, "{spoken:?}");
    assert!(!spoken.iter().any(|s| s.contains("paper cup") || s.contains("mug")), "{spoken:?}");
}

#[test]
fn glimpses_do_not_hold_the_user_as_a_check_does() {
    let paper_cup: (Vec3, Vec3) = (Vec3::new(0.05, -0.4, -3.0), Vec3::new(0.045, 0.04, 0.045));
    let mut rig = Rig::new(true);
    rig.say("find my thermos");
    for _ in 0..4 {
        rig.frame(&[paper_cup], &[("cup", 0.6, paper_cup)]);
    }
    assert_eq!(rig.requests().len(), 1, "{:?}", rig.requests());
    assert!(!rig.engine.ground().checking(), "a glimpse in flight does not keep the user standing");
    let (mut checked, _) = candidate("find the thermos", "bottle");
    assert!(checked.engine.ground().checking());
    checked.frame(&[THERMOS], &[("bottle", 0.8, THERMOS)]);
    assert!(checked.engine.ground().checking());
}

#[test]
fn a_single_box_is_no_lead_until_a_few_agree() {
    let paper_cup: (Vec3, Vec3) = (Vec3::new(0.05, -0.4, -3.0), Vec3::new(0.045, 0.04, 0.045));
    let mut rig = Rig::new(true);
    rig.say("find my thermos");
    rig.frame(&[paper_cup], &[("cup", 0.6, paper_cup)]);
    assert_eq!(rig.engine.ground().entities().len(), 1, "placed");
    assert!(rig.engine.ground().leads(glam::Vec2::ZERO, 0.0).is_empty(), "one box may be a false positive");
    for _ in 1..super::stage::MIN_CANDIDATE_HITS {
        rig.frame(&[paper_cup], &[("cup", 0.6, paper_cup)]);
    }
    assert_eq!(rig.engine.ground().leads(glam::Vec2::ZERO, 0.0).len(), 1);
}

/// A thermos-sized steel bottle ruled out, then placed again 20 cm over (as pose drift does
/// from another spot minutes later): the new entity's requests are out.
fn ruled_out_then_placed_again() -> (Rig, u32, Vec<crate::ground::LlmRequest>) {
    let (mut rig, first) = candidate("find the thermos", "bottle");
    for r in &first {
        rig.answer(r.id, "steel water bottle", 0.9);
    }
    // Seen on for a while: the verdict is said, and long enough ago not to be one repeated at once.
    for _ in 0..250 {
        rig.frame(&[THERMOS], &[("bottle", 0.8, THERMOS)]);
    }
    let old_id = first[0].entity_id;
    let moved = (THERMOS.0 + Vec3::new(0.2, 0.0, 0.0), THERMOS.1);
    for _ in 0..8 {
        rig.frame(&[moved], &[("bottle", 0.8, moved)]);
    }
    let again: Vec<_> = rig.requests().into_iter().filter(|r| r.entity_id != old_id).collect();
    assert_eq!(again.len(), 3, "the LLM is asked about it as about any other: {again:?}");
    let new_id = again[0].entity_id;
    assert!(rig.engine.ground().placed_leads().iter().all(|e| e.id != new_id), "not walked to before an answer names it");
    (rig, new_id, again)
}

#[test]
fn a_look_alike_placed_again_where_it_was_ruled_out_is_checked_quietly() {
    let (mut rig, _, again) = ruled_out_then_placed_again();
    for r in &again {
        rig.answer(r.id, "steel water bottle", 0.9);
    }
    // Time for the speech queue to say what it holds.
    for _ in 0..100 {
        rig.frame(&[], &[]);
    }
    let spoken = rig.spoken();
    assert_eq!(spoken.iter().filter(|s| s.contains("That is a steel water bottle")).count(), 1, "{spoken:?}");
    assert_eq!(spoken.iter().filter(|s| s.contains("Checking")).count(), 1, "{spoken:?}");
    assert!(rig.locks().is_empty());
}

#[test]
fn the_wanted_object_beside_a_look_alike_ruled_out_still_locks() {
    let (mut rig, new_id, again) = ruled_out_then_placed_again();
    for r in &again {
        rig.answer(r.id, "thermos cup", 0.9);
    }
    let locks = rig.locks();
    assert_eq!(locks.len(), 1, "{:?}", rig.spoken());
    assert_eq!(locks[0].entity_id, Some(new_id));
}
