//! The in-silico replication of the paper's user study (`touvigation study`): simulated blind
//! participants in the study rooms, every target position, under three conditions, measured the
//! way the paper measured its 12 participants (success, time with failures scored at the 240 s
//! cap, time of the successes), plus what a simulation can count and a study could not:
//! collisions, touches of wrong objects, distance to the target over time.
//!
//! - Touvigation: the whole engine in the loop on simulated sensors (depth, detector, tracking,
//!   pedometer, hand pose), the simulated LLM oracle answering its requests (or none, offline);
//!   the participant acts on the engine's structured cues ([`crate::output::Cue`]).
//! - Describe on demand and unassisted: [`baselines`].
//!
//! A seed is a participant: the same person (body, gait, errors) does every condition, as in the
//! paper's within-subjects design. Everything is seeded; results do not depend on thread count.

pub mod baselines;
pub mod contact;
pub mod guided;
pub mod mover;
pub mod person;
pub mod report;

use glam::Vec2;
use serde::Serialize;

use super::distractors::with_similar_distractors;
use super::ground_eval::answer_request;
use super::options::SimOptions;
use super::oracle::{LlmOracle, OracleOptions};
use super::room::Room;
use super::run::Simulator;
use super::{BodyModel, SimError, Walker};
use crate::ground::stage::BoxFate;
use crate::input::{Input, SettingsPatch};
use crate::output::{Cue, Output};
use crate::rng::Rng;
use crate::speech::estimate_speech_duration_s;
use crate::{Config, Engine};
use contact::Touchables;
use guided::GuidedWalker;
use mover::Mover;
use person::{Person, Swept};

/// The paper's cap: a trial not finished by then failed and is scored at the cap.
pub const CAP_S: f64 = 240.0;
/// The within-reach band of the distance plot (the hand stage starts about here).
pub const WITHIN_REACH_M: f32 = 0.75;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Condition {
    Touvigation,
    /// The engine without an LLM (offline identification).
    TouvigationOffline,
    DescribeOnDemand,
    Unassisted,
}

impl Condition {
    pub const ALL: [Condition; 4] = [Condition::Touvigation, Condition::TouvigationOffline, Condition::DescribeOnDemand, Condition::Unassisted];

    pub fn name(self) -> &'static str {
        match self {
            Condition::Touvigation => "touvigation",
            Condition::TouvigationOffline => "touvigation_offline",
            Condition::DescribeOnDemand => "describe_on_demand",
            Condition::Unassisted => "unassisted",
        }
    }

    pub fn parse(s: &str) -> Option<Condition> {
        Condition::ALL.into_iter().find(|c| c.name() == s)
    }

    /// The paper's figure for the condition it corresponds to: (successes of 48, mean time s).
    pub fn paper(self) -> Option<(u32, f64)> {
        match self {
            Condition::Touvigation => Some((48, 77.5)),
            Condition::DescribeOnDemand => Some((28, 170.1)),
            Condition::Unassisted => Some((41, 105.9)),
            Condition::TouvigationOffline => None,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Ending {
    /// The hand touched the target.
    Success,
    /// The person took another object for the target.
    WrongTarget,
    Timeout,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TrialOutcome {
    pub condition: Condition,
    pub room: String,
    pub target: usize,
    pub seed: u64,
    pub ending: Ending,
    /// Time to the touch; failures are scored at the cap, as in the paper.
    pub time_s: f64,
    pub collisions: u32,
    pub wrong_touches: u32,
    /// Touvigation: when the target was locked and when the hand stage was first entered.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lock_s: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reach_s: Option<f64>,
    /// Horizontal distance from the body to the target, once per second from 0 (held at its
    /// last value after the trial ends).
    pub distance_m: Vec<f32>,
    /// With [`StudySettings::trace`]: the engine's transcript and when each cue was acted on.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub trace: Vec<String>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct StudySettings {
    pub cap_s: f64,
    pub swept: Swept,
    /// Look-alikes of the target: one beside it and this many at other target positions.
    pub distractors_elsewhere: usize,
    pub oracle: OracleOptions,
    pub trace: bool,
}

impl Default for StudySettings {
    fn default() -> Self {
        StudySettings { cap_s: CAP_S, swept: Swept::default(), distractors_elsewhere: 2, oracle: OracleOptions::default(), trace: false }
    }
}

/// One participant (`seed`) looking for target `target_number` in `room` under `condition`.
pub fn run_trial(room: &Room, target_number: usize, seed: u64, condition: Condition, settings: &StudySettings) -> Result<TrialOutcome, SimError> {
    let target =
        room.target(target_number).ok_or_else(|| SimError::NoSuchTarget { room: room.name.clone(), number: target_number, count: room.targets.len() })?.clone();
    // The same room, look-alikes and person in every condition.
    let room = with_similar_distractors(room, &target, true, settings.distractors_elsewhere, seed);
    let person = Person::draw(settings.swept, &mut Rng::fork(seed, "participant"));
    let mut opts = SimOptions { seed, user_height_m: person.height_m, target_lock_at_s: None, max_duration_s: settings.cap_s, ..SimOptions::default() };
    opts.detector.min_box_side *= settings.swept.detector_size_scale;
    opts.detector.full_box_side *= settings.swept.detector_size_scale;
    let body = BodyModel::new(person.height_m, &opts.camera, &mut Rng::fork(seed, "body"));
    let mover = Mover::new(&room, body.clone());
    let touch = Touchables::new(&room, &target);
    let goal = touch.target_centre();
    let rng = Rng::fork(seed ^ target_number as u64, "walker");
    let mut outcome = TrialOutcome {
        condition,
        room: room.name.clone(),
        target: target_number,
        seed,
        ending: Ending::Timeout,
        time_s: settings.cap_s,
        collisions: 0,
        wrong_touches: 0,
        lock_s: None,
        reach_s: None,
        distance_m: Vec::new(),
        trace: Vec::new(),
    };
    let (ending, positions) = match condition {
        Condition::Touvigation | Condition::TouvigationOffline => {
            let walker = GuidedWalker::new(person.clone(), mover, touch, baselines::furniture_parts(&room), rng);
            let inbox = walker.inbox.clone();
            if settings.trace {
                inbox.borrow_mut().log = Some(Vec::new());
            }
            let mut sim = Simulator::new(&room, &target, &opts, Box::new(walker), body);
            let mut oracle_opts = settings.oracle.clone();
            oracle_opts.clear_crop_side *= settings.swept.llm_crop_scale;
            oracle_opts.blind_crop_side *= settings.swept.llm_crop_scale;
            let oracle = (condition == Condition::Touvigation).then(|| LlmOracle::new(&room, &target, oracle_opts, seed));
            let trace = settings.trace.then_some(&mut outcome.trace);
            let ending = run_engine(&mut sim, oracle, &person, seed, &inbox, trace);
            {
                let b = inbox.borrow();
                outcome.collisions = b.collisions;
                outcome.wrong_touches = b.wrong_touches;
                outcome.lock_s = b.lock_s;
                outcome.reach_s = b.reach_s;
            }
            let positions: Vec<(f64, Vec2)> = sim.truth().iter().map(|f| (f.t_s, Vec2::from_array(f.body_position_m))).collect();
            if settings.trace {
                outcome.trace.extend(inbox.borrow_mut().log.take().unwrap_or_default());
                let mut next_s = 0.0;
                for f in sim.truth() {
                    if f.t_s >= next_s {
                        next_s += 1.0;
                        let p = Vec2::from_array(f.body_position_m);
                        outcome.trace.push(format!(
                            "    {:7.3} truth body ({:.2}, {:.2}) yaw {:.0} deg, {:?}, {:.2} m from the target, palm {:.2?} {:?}",
                            f.t_s,
                            p.x,
                            p.y,
                            f.body_yaw_rad.to_degrees(),
                            f.activity,
                            p.distance(Vec2::new(goal.x, goal.z)),
                            f.palm_center_room_m,
                            f.hand_miss
                        ));
                    }
                }
                let mut seen: Vec<(i64, u32, f32)> = Vec::new();
                // Detections carry the sensor clock; the trace is on the trial's clock.
                let offset_s = sim.frame_clock_offset_s();
                for (t, b) in sim.target_detections() {
                    let t = t - offset_s;
                    let (second, side) = (t.floor() as i64, ((b[2] - b[0]) * (b[3] - b[1])).max(0.0).sqrt());
                    match seen.last_mut() {
                        Some(last) if last.0 == second => {
                            last.1 += 1;
                            last.2 = last.2.max(side);
                        }
                        _ => seen.push((second, 1, side)),
                    }
                }
                for (second, n, side) in seen {
                    outcome.trace.push(format!(
                        "    {:7.3} truth: the detector reported the target {n} times this second (box side up to {:.1} %)",
                        second as f64 + 0.999,
                        side * 100.0
                    ));
                }
                // Stable, keyed by the line's time or its parent's.
                let mut key = 0.0;
                let mut keyed: Vec<(f64, String)> = std::mem::take(&mut outcome.trace)
                    .into_iter()
                    .map(|l| {
                        key = trace_time(&l).unwrap_or(key);
                        (key, l)
                    })
                    .collect();
                keyed.sort_by(|a, b| a.0.total_cmp(&b.0));
                outcome.trace = keyed.into_iter().map(|(_, l)| l).collect();
            }
            (ending, positions)
        }
        Condition::DescribeOnDemand => {
            let mut w = baselines::DescribeWalker::new(&room, &target, person, mover, rng);
            w.set_logging(settings.trace);
            let (positions, _) = run_kinematic(&mut w, settings.cap_s, |w| w.ending());
            outcome.trace.extend(w.take_log());
            outcome.collisions = w.collisions();
            outcome.wrong_touches = w.wrong_touches();
            (w.ending(), positions)
        }
        Condition::Unassisted => {
            let mut w = baselines::UnassistedWalker::new(&room, &target, person, mover, rng);
            w.set_logging(settings.trace);
            let (positions, _) = run_kinematic(&mut w, settings.cap_s, |w| w.ending());
            outcome.trace.extend(w.take_log());
            outcome.collisions = w.collisions();
            outcome.wrong_touches = w.wrong_touches();
            (w.ending(), positions)
        }
    };
    if let Some((t, e)) = ending.filter(|(t, _)| *t <= settings.cap_s) {
        outcome.ending = e;
        outcome.time_s = if e == Ending::Success { t } else { settings.cap_s };
    }
    outcome.distance_m = distance_trace(&positions, Vec2::new(goal.x, goal.z), settings.cap_s);
    Ok(outcome)
}

/// The engine in the loop: sensors from the simulator, the oracle answering LLM requests, cues
/// passed to the walker when they have been spoken and reacted to.
fn run_engine(
    sim: &mut Simulator<'_>,
    mut oracle: Option<LlmOracle>,
    person: &Person,
    seed: u64,
    inbox: &std::rc::Rc<std::cell::RefCell<guided::Inbox>>,
    mut trace: Option<&mut Vec<String>>,
) -> Option<(f64, Ending)> {
    let config = Config { user_height_m: person.height_m, seed, ..Config::default() };
    let mut engine = Engine::new(config.clone());
    let llm = Input::Settings(SettingsPatch { llm_enabled: Some(oracle.is_some()), ..SettingsPatch::default() });
    let _ = engine.handle_input(0.0, llm);
    let mut voice = Voice { speaking_until_s: 0.0, reaction_s: person.swept.reaction_s as f64, rate: config.speech_rate };
    // Traced: the walking route's turns whenever they move (10 cm), to tell a route that flips
    // from a user who strays. (The walk stage's own snapshot: the engine's whole one samples
    // the depth points, too much for every input.)
    let mut traced_turns: Vec<[i32; 2]> = Vec::new();
    // And the far sightings the search may walk toward, whenever they move (50 cm).
    let mut traced_leads: Vec<[i32; 3]> = Vec::new();
    // And the placed look-alikes still in question (where, hits, LLM answers), whenever one
    // is added, moves or is answered about.
    let mut traced_placed: Vec<(u32, [i32; 2], usize)> = Vec::new();
    // And each search leg as it starts: where it ends and where its tour goes on to.
    let mut traced_leg: Option<[i32; 4]> = None;
    while let Some((t_s, input)) = sim.next() {
        if let Some(t) = trace.as_deref_mut() {
            let leads = engine.ground().far_lead_details();
            let cells: Vec<[i32; 3]> = leads.iter().map(|l| [(l.point_m.x * 2.0).round() as i32, (l.point_m.y * 2.0).round() as i32, l.glimpses.len() as i32]).collect();
            if cells != traced_leads {
                let shown: Vec<String> = leads
                    .iter()
                    .map(|l| {
                        if l.glimpses.is_empty() {
                            format!("({:.1}, {:.1})", l.point_m.x, l.point_m.y)
                        } else {
                            format!("(#{} {:.1}, {:.1} said {})", l.id, l.point_m.x, l.point_m.y, l.glimpses.join("/"))
                        }
                    })
                    .collect();
                t.push(format!("  {t_s:7.3}   engine far sightings: [{}]", shown.join(" ")));
                traced_leads = cells;
            }
            let in_question = engine.ground().placed_leads();
            let placed: Vec<(u32, [i32; 2], usize)> =
                in_question.iter().map(|e| (e.id, [(e.centre_m.x * 2.0).round() as i32, (e.centre_m.z * 2.0).round() as i32], e.opinions.len() + e.glimpses.len())).collect();
            if placed != traced_placed {
                let shown: Vec<String> = in_question
                    .iter()
                    .map(|e| {
                        let glimpsed: Vec<&str> = e.glimpses.iter().map(|o| o.key.as_str()).collect();
                        format!("#{} {} ({:.1}, {:.1}) {} hits {} answers, glimpsed {glimpsed:?}", e.id, crate::ground::stage::display_label(e), e.centre_m.x, e.centre_m.z, e.hits, e.opinions.len())
                    })
                    .collect();
                t.push(format!("  {t_s:7.3}   engine placed leads: [{}]", shown.join("; ")));
                traced_placed = placed;
            }
            let leg = engine.search_leg_m();
            let cells = leg.map(|(end, goal)| {
                let goal = goal.unwrap_or(glam::Vec2::splat(-99.0));
                [(end.x * 2.0).round() as i32, (end.y * 2.0).round() as i32, (goal.x * 2.0).round() as i32, (goal.y * 2.0).round() as i32]
            });
            if cells != traced_leg {
                if let Some((end, goal)) = leg {
                    let goal = goal.map_or_else(|| "a scan there".to_string(), |g| format!("on to ({:.1}, {:.1})", g.x, g.y));
                    t.push(format!("  {t_s:7.3}   engine search leg to ({:.1}, {:.1}), {goal}", end.x, end.y));
                }
                traced_leg = cells;
            }
            if let Some(route) = engine.walk().snapshot().route {
                let turns: Vec<[i32; 2]> = route.waypoints_m.iter().skip(1).map(|p| [(p[0] * 10.0).round() as i32, (p[1] * 10.0).round() as i32]).collect();
                if turns != traced_turns {
                    let shown: Vec<String> = route.waypoints_m.iter().skip(1).map(|p| format!("({:.1}, {:.1})", p[0], p[1])).collect();
                    t.push(format!("  {t_s:7.3}   engine route via {} ({:.1} m)", shown.join(" "), route.length_m));
                    traced_turns = turns;
                }
            }
        }
        for _ in 0..16 {
            let Some(deadline) = engine.next_timeout().filter(|d| *d <= t_s) else {
                break;
            };
            engine.handle_timeout(deadline);
            drain(&mut engine, sim, &mut oracle, inbox, &mut voice, trace.as_deref_mut());
        }
        let hand = matches!(input, Input::HandPose(_));
        // The target's boxes in a detection set, to trace what the engine made of them.
        let target_boxes: Vec<usize> = match (&input, trace.is_some()) {
            (Input::Detections(d), true) => {
                d.items.iter().enumerate().filter(|(_, b)| sim.detection_owner(d.frame_timestamp_s, b.box_norm) == Some(crate::sim::scene::Owner::Target)).map(|(i, _)| i).collect()
            }
            _ => Vec::new(),
        };
        let _ = engine.handle_input(t_s, input);
        if let Some(t) = trace.as_deref_mut() {
            for i in target_boxes {
                let fate = engine.ground().box_fates().get(i).copied();
                let status = |id: u32| engine.ground().entities().iter().find(|e| e.id == id).map_or_else(|| "forgotten".to_string(), |e| format!("{:?} {}", e.status, crate::ground::stage::display_label(e)));
                let said = match fate {
                    Some(BoxFate::Entity(id)) => format!("to #{id} ({})", status(id)),
                    Some(BoxFate::New(id)) => format!("started #{id}"),
                    Some(BoxFate::Inside(id)) => format!("dropped inside #{id} ({})", status(id)),
                    Some(BoxFate::Unplaced) => "not placed".to_string(),
                    Some(BoxFate::NoPose) | None => "no pose".to_string(),
                };
                t.push(format!("  {t_s:7.3}   target box {said}"));
            }
        }
        if hand {
            if let Some(t) = trace.as_deref_mut() {
                let truth = sim.truth().last().and_then(|f| f.palm_center_room_m);
                t.push(format!(
                    "  {t_s:7.3}   hand pose: engine {}, true palm {truth:.2?}",
                    serde_json::to_string(&engine.snapshot().reach).unwrap_or_default()
                ));
            }
        }
        drain(&mut engine, sim, &mut oracle, inbox, &mut voice, trace.as_deref_mut());
        // What the person said by now (their voice goes in like any other input).
        loop {
            let said = {
                let mut b = inbox.borrow_mut();
                match b.says.front() {
                    Some((at, _)) if *at <= t_s => b.says.pop_front(),
                    _ => None,
                }
            };
            let Some((_, text)) = said else { break };
            if let Some(t) = trace.as_deref_mut() {
                t.push(format!("  {t_s:7.3}   participant says {text:?}"));
            }
            let _ = engine.handle_input(t_s, Input::UserCommand(crate::input::UserCommand { text, source: crate::input::CommandSource::Voice }));
            drain(&mut engine, sim, &mut oracle, inbox, &mut voice, trace.as_deref_mut());
        }
        if let Some(end) = inbox.borrow().ending {
            return Some(end);
        }
    }
    if let Some(t) = trace {
        let snap = engine.snapshot();
        t.push(format!("  {:7.3} engine at the end: stage {:?}, walk {}", snap.t_s, snap.stage, serde_json::to_string(&snap.walk).unwrap_or_default()));
    }
    inbox.borrow().ending
}

/// The host's speech as the participant hears it: when what was emitted will have been said,
/// and how long after hearing a cue they act on it.
struct Voice {
    speaking_until_s: f64,
    reaction_s: f64,
    rate: f32,
}

fn drain(
    engine: &mut Engine,
    sim: &mut Simulator<'_>,
    oracle: &mut Option<LlmOracle>,
    inbox: &std::rc::Rc<std::cell::RefCell<guided::Inbox>>,
    voice: &mut Voice,
    mut trace: Option<&mut Vec<String>>,
) {
    while let Some(e) = engine.poll_output() {
        match &e.output {
            Output::TargetLocked(_) => {
                let mut b = inbox.borrow_mut();
                b.lock_s = b.lock_s.or(Some(e.t_s));
            }
            Output::StageChanged { to: crate::output::Stage::Reaching, .. } => {
                let mut b = inbox.borrow_mut();
                b.reach_s = b.reach_s.or(Some(e.t_s));
            }
            _ => {}
        }
        if let Some(t) = trace.as_deref_mut() {
            match &e.output {
                // The request's prompt is long; who it is about and from how many views is enough.
                Output::LlmRequest(req) => {
                    let side = req.views.iter().map(|v| crate::ground::vote::box_side(&v.box_norm)).fold(0.0f32, f32::max);
                    t.push(format!("  {:7.3}   engine asks the LLM ({:?}) about #{} from {} views (box side up to {:.1} %)", e.t_s, req.purpose, req.entity_id, req.views.len(), side * 100.0));
                }
                Output::LlmCancel { .. } => {}
                _ => t.push(crate::transcript::line(&e)),
            }
        }
        match &e.output {
            Output::LlmRequest(req) => {
                if let Some(o) = oracle.as_mut() {
                    answer_request(sim, o, e.t_s, req);
                    // What the model will say and what the views really showed.
                    if let (Some(t), Some(a)) = (trace.as_deref_mut(), o.answers.last().filter(|a| a.request_id == req.id)) {
                        let said = a.said.as_deref().unwrap_or("(no answer)");
                        t.push(format!("  {:7.3}     the LLM will say {said:?} about #{} (it shows {})", e.t_s, req.entity_id, a.truth.as_deref().unwrap_or("nothing known")));
                    }
                }
            }
            Output::Utterance(u) => {
                // The host speaks utterances one after another; an interrupting one cuts off
                // what was being said and what was queued behind it.
                let start = if u.interrupt { e.t_s } else { e.t_s.max(voice.speaking_until_s) };
                let end = start + estimate_speech_duration_s(&u.text, u.language, voice.rate);
                voice.speaking_until_s = end;
                let mut b = inbox.borrow_mut();
                if u.interrupt {
                    b.cues.retain(|(ready, _)| *ready <= e.t_s);
                    b.holds.retain(|h| *h <= e.t_s);
                    b.soft_holds.retain(|h| *h <= e.t_s);
                }
                if let Some(cue) = &u.cue {
                    let redirects = matches!(cue, Cue::Turn { .. } | Cue::Found { .. } | Cue::Stop | Cue::Arrived { .. } | Cue::ReachTurn { .. } | Cue::Retry)
                        || matches!(cue, Cue::Walk { clock, .. } if *clock != 12);
                    if redirects {
                        b.holds.push_back(start);
                    } else if matches!(cue, Cue::Walk { .. }) {
                        b.soft_holds.push_back(start);
                    }
                    // "Stop" is acted on at its first word, and so is "That is the thermos cup":
                    // a hand feeling its way stops there, it does not sweep on while the sentence
                    // ends. Everything else is acted on once heard out.
                    let heard = if matches!(cue, Cue::Stop | Cue::Reached) { start } else { end };
                    let ready = heard + voice.reaction_s;
                    let at = b.cues.iter().position(|(r, _)| *r > ready).unwrap_or(b.cues.len());
                    b.cues.insert(at, (ready, cue.clone()));
                    if let Some(t) = trace.as_deref_mut() {
                        t.push(format!("          -> acted on at {ready:.2}: {cue:?}"));
                    }
                }
            }
            _ => {}
        }
    }
}

/// Body positions (floor x, z) by session time.
type Positions = Vec<(f64, Vec2)>;

/// The session time a trace line starts with (continuation lines sort after their parent).
fn trace_time(line: &str) -> Option<f64> {
    line.split_whitespace().next().and_then(|w| w.parse().ok())
}

/// A baseline without sensors or engine: the walker alone at 20 Hz. Returns the body positions.
fn run_kinematic<W: Walker>(w: &mut W, cap_s: f64, ending: impl Fn(&W) -> Option<(f64, Ending)>) -> (Positions, Option<(f64, Ending)>) {
    let mut positions = Vec::new();
    let steps = (cap_s * 20.0).ceil() as usize;
    for i in 0..=steps {
        let t = i as f64 / 20.0;
        let s = w.body_at(t);
        positions.push((t, s.position_m));
        if let Some(end) = ending(w) {
            return (positions, Some(end));
        }
    }
    (positions, ending(w))
}

/// Distance to `goal` once per second up to the cap, held at the last known value.
fn distance_trace(positions: &[(f64, Vec2)], goal: Vec2, cap_s: f64) -> Vec<f32> {
    let n = cap_s.floor() as usize + 1;
    let mut out = Vec::with_capacity(n);
    let mut j = 0;
    let mut last = positions.first().map_or(0.0, |(_, p)| p.distance(goal));
    for k in 0..n {
        while j < positions.len() && positions[j].0 <= k as f64 {
            last = positions[j].1.distance(goal);
            j += 1;
        }
        out.push(last);
    }
    out
}

/// Per-condition figures, as `touvigation study --json` prints them.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ConditionSummary {
    pub trials: usize,
    pub successes: usize,
    pub success_rate: f64,
    /// Failures scored at the cap.
    pub mean_time_s: f64,
    pub median_time_s: f64,
    pub mean_success_time_s: Option<f64>,
    pub timeouts: usize,
    pub wrong_targets: usize,
    pub collisions: u64,
    pub collisions_per_trial: f64,
    pub wrong_touches: u64,
}

pub fn summarise(outcomes: &[TrialOutcome]) -> ConditionSummary {
    let n = outcomes.len();
    let ok: Vec<f64> = outcomes.iter().filter(|o| o.ending == Ending::Success).map(|o| o.time_s).collect();
    let mut times: Vec<f64> = outcomes.iter().map(|o| o.time_s).collect();
    times.sort_by(f64::total_cmp);
    let collisions: u64 = outcomes.iter().map(|o| o.collisions as u64).sum();
    ConditionSummary {
        trials: n,
        successes: ok.len(),
        success_rate: ok.len() as f64 / n.max(1) as f64,
        mean_time_s: times.iter().sum::<f64>() / n.max(1) as f64,
        median_time_s: times.get(n / 2).copied().unwrap_or(0.0),
        mean_success_time_s: (!ok.is_empty()).then(|| ok.iter().sum::<f64>() / ok.len() as f64),
        timeouts: outcomes.iter().filter(|o| o.ending == Ending::Timeout).count(),
        wrong_targets: outcomes.iter().filter(|o| o.ending == Ending::WrongTarget).count(),
        collisions,
        collisions_per_trial: collisions as f64 / n.max(1) as f64,
        wrong_touches: outcomes.iter().map(|o| o.wrong_touches as u64).sum(),
    }
}
