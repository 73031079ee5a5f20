//! Every sentence the engine says, in English and Mandarin. Stages pick a `Phrase`; only this
//! module knows words.
//!
//! Walking guidance follows the paper's embodied vocabulary (section 4.3): directions are clock
//! hours relative to the user's current facing (12 = straight ahead), distances are the user's own
//! steps. Metres appear only in [`Phrase::DistanceMetres`], which answers an explicit question.

use crate::output::{BodyMeasure, BodyUnit, Cue};
use crate::Language;

/// Which side to pass an obstacle on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Side {
    Left,
    Right,
}

#[derive(Debug, Clone, PartialEq)]
pub enum Phrase {
    Ready,
    TrackingLost,
    TrackingLimited,
    TrackingRestored,
    CameraStalled,
    CameraResumed,
    /// Depth had been coming and stopped: new obstacles are not seen.
    DepthLost,
    DepthResumed,
    LookingFor { object: String },
    Stopped,
    Paused,
    Resumed,
    NothingToRepeat,
    NotUnderstood { heard: String },
    InputRejected,
    // Walking guidance (foot envelope). `clock` is an hour 1..=12 (0 and values above 12 wrap);
    // `steps` below 1 are said as 1, because the step formula is `max(1, round(d / s_hat))`.
    /// Face a new direction (12 = "straight ahead").
    TurnTo { clock: u8 },
    /// The current segment: its direction and length.
    TurnAndWalk { clock: u8, steps: u32 },
    /// The current segment when the user already faces it.
    WalkAhead { steps: u32 },
    /// Progress along the current segment.
    StepsLeft { steps: u32 },
    /// The turn at the end of the current segment.
    ThenTurn { clock: u8 },
    /// An obstacle on or near the path; `label` is the detector's name when it has one.
    ObstacleAhead { label: Option<String>, keep: Side },
    /// Safety: something right in front of the user.
    StopObstacle { label: Option<String> },
    /// Correction: the user walks away from the segment.
    WrongWay { clock: u8 },
    /// Correction: the user walked past the end of the segment.
    PassedTurn { clock: u8 },
    /// Correction: the user left the planned path; `clock`/`steps` lead back onto it.
    OffRoute { clock: u8, steps: u32 },
    /// The target is within reach (the hand stage takes over).
    Arrived { object: String, clock: u8 },
    /// No free standing spot next to the target; this is the nearest reachable point.
    Unreachable { object: String, clock: u8, steps: u32 },
    /// The planner has no path yet (the map is still growing).
    NoRouteYet,
    /// The path runs into space the map has not seen.
    UnmappedAhead,
    /// The answer to "how far?": the only phrase that says metres.
    DistanceMetres { metres: f32, steps: u32 },
    // Grounding (torso envelope).
    /// Still searching: a reminder to keep scanning.
    StillLooking,
    /// Nothing found from here after a full turn: walk this way to look further; `then_scan`:
    /// scan at the end (otherwise another leg of the way follows).
    Explore { clock: u8, steps: u32, then_scan: bool },
    /// The user stopped on a leg, facing its way, as at something in the way: a new leg around it.
    Detour { clock: u8, steps: u32, then_scan: bool },
    /// At the end of an exploration leg: scan again.
    ScanAgain,
    /// A candidate is being checked with the LLM.
    Checking { object: String },
    /// A checked candidate is something else. `walking_on`: the user is on an exploration leg,
    /// so they are not told to stop and scan (they keep walking the leg).
    NotIt { object: String, label: String, walking_on: bool },
    /// The target is confirmed and locked. `certain` is false when no LLM double-checked it.
    /// `way`: where the way there starts, when it leaves more than a quarter turn from the
    /// object's own direction (round the table it stands on): the turn asked for is that one.
    Found { object: String, support: Support, clock: u8, steps: u32, certain: bool, way: Option<u8> },
    /// The LLM does not answer: identification goes on without it.
    CheckingUnavailable,
    /// The locked object is no longer where it was.
    TargetGone { object: String },
    /// The user said the locked object is not the one: searching again.
    UserRejected { object: String },
    /// "That's not it" with nothing found yet.
    NothingFoundYet,
    /// "What is around me": labels with their clock direction and steps, nearest first.
    Surroundings { items: Vec<(String, u8, u32)> },
    NothingAround,
    // Reaching (hand envelope).
    /// Small body turn so the torso faces the target.
    ReachTurn { side: Side },
    /// Facing it, on entering the hand stage: its height zone and the posture that brings the
    /// hand there, said alone so that the user gets into it at once.
    ReachContext { zone: Option<HeightZone>, posture: Option<Posture> },
    /// The touch route and the gist of how it feels, said after the first hand cue
    /// (`ReachStage`): "Find the table edge, then the thermos cup. Smooth metal cylinder."
    ReachFeel { anchors: Vec<String>, relation: String, tactile: Option<(String, bool)> },
    /// Large to small tactile anchors, and where the object is relative to the last large one.
    TouchRoute { anchors: Vec<String>, relation: String },
    /// How the object feels; `generic` when from the built-in knowledge base.
    Tactile { description: String, generic: bool },
    /// Move the hand: left/right, up/down, forward, in palms and forearms.
    HandCue(crate::reach::guide::HandCue),
    ShowHand,
    /// The hand was last seen close to the object, which is below or beside the camera's view
    /// (a floor or low-shelf target): the hand cannot be seen there, so the user keeps
    /// reaching where they were sent and feels for it, rather than bringing the hand back up.
    HandOutOfView,
    /// The hand got no closer for a while: it comes down and the hand stage starts over.
    ReachRetry { object: String },
    /// The palm touches the target.
    Reached { object: String },
    /// The user felt nothing where the hand was said to be on it: guided on from there.
    NotFelt,
    /// Guided on after "I can't feel it", the hand is where the depth camera sees the object
    /// (its own view of the hand may be the object in front of it): feel around it.
    FeelAround,
    MovedAway { object: String },
    // The clock-direction tutorial (guide/tutorial.rs).
    /// What clock directions are, and the first one to face.
    TutorialIntro { clock: u8 },
    /// Face this clock direction (relative to where the user faces now).
    TutorialTurn { clock: u8 },
    /// Not facing it yet: keep turning toward `side`.
    TutorialMore { side: Side },
    /// A direction not found in time; on to the next.
    TutorialSkip,
    /// Walk this many steps straight ahead; the count goes down.
    TutorialWalk { steps: u32 },
    /// Steps still to walk.
    TutorialCount { steps: u32 },
    /// The end: how many of the asked directions were faced.
    TutorialDone { faced: usize, asked: usize },
    /// The end, without the walk: the floor ahead is too short.
    TutorialNoRoom { faced: usize, asked: usize },
}

/// A posture that brings the hand to the object's height.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Posture {
    Squat,
    BendOver,
    ReachUp,
}

/// Where a found object stands, as said to the user.
#[derive(Debug, Clone, PartialEq)]
pub enum Support {
    On(String),
    Floor,
    /// On a surface at this height zone.
    AtHeight(HeightZone),
    Unknown,
}

/// Body-relative height bands (scaled by the user's height).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HeightZone {
    Ankle,
    Knee,
    Waist,
    Chest,
    Shoulder,
    AboveHead,
}

impl HeightZone {
    /// The zone of a height above the floor for a user `user_height_m` tall. Band edges are
    /// anthropometric fractions of stature: knee 0.28, hip/waist 0.53, chest 0.72, shoulder 0.82.
    pub fn of(height_m: f32, user_height_m: f32) -> HeightZone {
        let f = height_m / user_height_m.max(0.5);
        if !f.is_finite() || f < 0.15 {
            HeightZone::Ankle
        } else if f < 0.40 {
            HeightZone::Knee
        } else if f < 0.62 {
            HeightZone::Waist
        } else if f < 0.78 {
            HeightZone::Chest
        } else if f < 0.95 {
            HeightZone::Shoulder
        } else {
            HeightZone::AboveHead
        }
    }

    fn english(self) -> &'static str {
        match self {
            HeightZone::Ankle => "ankle height",
            HeightZone::Knee => "knee height",
            HeightZone::Waist => "waist height",
            HeightZone::Chest => "chest height",
            HeightZone::Shoulder => "shoulder height",
            HeightZone::AboveHead => "above your head",
        }
    }

    fn mandarin(self) -> &'static str {
        match self {
            HeightZone::Ankle => "脚踝高度",
            HeightZone::Knee => "膝盖高度",
            HeightZone::Waist => "腰部高度",
            HeightZone::Chest => "胸口高度",
            HeightZone::Shoulder => "肩膀高度",
            HeightZone::AboveHead => "头顶上方",
        }
    }
}

impl Phrase {
    /// What the sentence asks the user to do (see [`Cue`]).
    pub fn cue(&self) -> Option<Cue> {
        let measure = |sign: i32, a: &crate::reach::guide::Amount| match *a {
            crate::reach::guide::Amount::Palms(n) => BodyMeasure { count: sign * n as i32, unit: BodyUnit::Palm },
            crate::reach::guide::Amount::Forearms(n) => BodyMeasure { count: sign * n as i32, unit: BodyUnit::Forearm },
        };
        let walk = |clock: u8, steps: u32| Cue::Walk { clock: hour(clock), steps: said_steps(steps) };
        Some(match self {
            Phrase::NotIt { walking_on: true, .. } => return None,
            Phrase::UserRejected { .. } => Cue::Scan { or_move: false },
            Phrase::LookingFor { .. } | Phrase::NotIt { .. } => Cue::Scan { or_move: false },
            Phrase::NoRouteYet => Cue::Scan { or_move: false },
            Phrase::StillLooking => Cue::Scan { or_move: true },
            Phrase::ScanAgain => Cue::Scan { or_move: false },
            Phrase::Explore { clock, steps, .. } | Phrase::Detour { clock, steps, .. } => walk(*clock, *steps),
            Phrase::TurnTo { clock } | Phrase::WrongWay { clock } | Phrase::PassedTurn { clock } => Cue::Turn { clock: hour(*clock) },
            Phrase::TurnAndWalk { clock, steps } | Phrase::OffRoute { clock, steps } | Phrase::Unreachable { clock, steps, .. } => walk(*clock, *steps),
            Phrase::WalkAhead { steps } | Phrase::StepsLeft { steps } => walk(12, *steps),
            Phrase::Found { clock, steps, way, .. } => Cue::Found { clock: hour(way.unwrap_or(*clock)), steps: said_steps(*steps) },
            Phrase::StopObstacle { .. } => Cue::Stop,
            Phrase::ObstacleAhead { keep, .. } => Cue::Keep { side: *keep },
            Phrase::Arrived { clock, .. } => Cue::Arrived { clock: hour(*clock) },
            Phrase::ReachTurn { side } => Cue::ReachTurn { side: *side },
            Phrase::ReachContext { zone, posture } => Cue::Posture { zone: *zone, posture: *posture },
            Phrase::HandCue(c) => Cue::Hand {
                right: c.lateral.map(|(side, a)| measure(if side == Side::Right { 1 } else { -1 }, &a)),
                up: c.vertical.map(|(v, a)| measure(if v == crate::reach::guide::Vertical::Up { 1 } else { -1 }, &a)),
                forward: c.forward.map(|(along, a)| measure(if along == crate::reach::guide::Along::Ahead { 1 } else { -1 }, &a)),
            },
            Phrase::ShowHand => Cue::ShowHand,
            Phrase::HandOutOfView => return None,
            Phrase::ReachRetry { .. } => Cue::Retry,
            Phrase::Reached { .. } => Cue::Reached,
            Phrase::FeelAround => Cue::FeelAround,
            Phrase::TutorialIntro { clock } | Phrase::TutorialTurn { clock } => Cue::Turn { clock: hour(*clock) },
            Phrase::TutorialMore { side } => Cue::Keep { side: *side },
            Phrase::TutorialWalk { steps } | Phrase::TutorialCount { steps } => walk(12, *steps),
            Phrase::TutorialDone { .. } | Phrase::TutorialNoRoom { .. } => Cue::Stop,
            _ => return None,
        })
    }

    pub fn text(&self, language: Language) -> String {
        match language {
            Language::English => self.english(),
            Language::Mandarin => self.mandarin(),
        }
    }

    fn english(&self) -> String {
        match self {
            Phrase::Ready => "Ready. Say what you are looking for.".into(),
            Phrase::TrackingLost => "Tracking lost. Stand still and point the phone at the room.".into(),
            Phrase::TrackingLimited => "Tracking is weak. Move slowly.".into(),
            Phrase::TrackingRestored => "Tracking is back.".into(),
            Phrase::CameraStalled => "The camera has stopped. Stand still.".into(),
            Phrase::CameraResumed => "The camera is working again.".into(),
            Phrase::DepthLost => "I can't see obstacles right now. Walk slowly and use your cane.".into(),
            Phrase::DepthResumed => "I can see obstacles again.".into(),
            Phrase::LookingFor { object } => format!("Looking for the {object}. Turn slowly to scan the room."),
            Phrase::Stopped => "Stopped.".into(),
            Phrase::Paused => "Paused. Say resume to continue.".into(),
            Phrase::Resumed => "Resuming.".into(),
            Phrase::NothingToRepeat => "Nothing to repeat yet.".into(),
            Phrase::NothingFoundYet => "I have not found anything yet.".into(),
            Phrase::NotUnderstood { heard } => format!("Sorry, I did not understand \"{heard}\"."),
            Phrase::InputRejected => "A sensor sent bad data. Guidance may be less reliable.".into(),
            Phrase::TurnTo { clock } => en_turn_sentence(*clock),
            Phrase::TurnAndWalk { clock, steps } if hour(*clock) == 12 => en_walk_ahead(*steps),
            Phrase::TurnAndWalk { clock, steps } => format!("Turn to {} o'clock. Walk {}.", hour(*clock), en_steps(*steps)),
            Phrase::WalkAhead { steps } => en_walk_ahead(*steps),
            Phrase::StepsLeft { steps } => match said_steps(*steps) {
                1 => "1 more step.".into(),
                n => format!("{n} more steps."),
            },
            Phrase::ThenTurn { clock } if hour(*clock) == 12 => "Then keep straight on.".into(),
            Phrase::ThenTurn { clock } => format!("Then turn to {} o'clock.", hour(*clock)),
            Phrase::ObstacleAhead { label, keep } => format!("{} ahead, keep {}.", en_label(label), en_side(*keep)),
            Phrase::StopObstacle { label } => match clean_label(label) {
                Some(l) => format!("Stop. {} right in front of you.", capitalised(l)),
                None => "Stop. Something is right in front of you.".into(),
            },
            Phrase::WrongWay { clock } if hour(*clock) == 12 => "Wrong way. Go straight ahead.".into(),
            Phrase::WrongWay { clock } => format!("Wrong way. Turn back to {} o'clock.", hour(*clock)),
            Phrase::PassedTurn { clock } => format!("You passed the turn. {}", en_turn_sentence(*clock)),
            Phrase::OffRoute { clock, steps } => format!("Off the path. {}", en_turn_and_walk(*clock, *steps)),
            Phrase::Arrived { object, clock } => {
                format!("Stop. The {} is within reach, {}.", en_object(object), en_at_clock(*clock))
            }
            Phrase::Unreachable { object, clock, steps } => format!(
                "The {} can't be reached directly. The closest spot is {}, {} away.",
                en_object(object),
                en_at_clock(*clock),
                en_steps(*steps)
            ),
            Phrase::NoRouteYet => "Looking for a way there. Turn slowly.".into(),
            Phrase::UnmappedAhead => "The way ahead isn't mapped yet. Walk slowly.".into(),
            Phrase::DistanceMetres { metres, steps } => match metres_text(*metres) {
                Some(m) if m == "1" => format!("About 1 metre, {}.", en_steps(*steps)),
                Some(m) => format!("About {m} metres, {}.", en_steps(*steps)),
                None => format!("About {}.", en_steps(*steps)),
            },
            Phrase::StillLooking => "Still looking. Keep turning slowly, or take a few steps into the room.".into(),
            Phrase::Explore { clock, steps, then_scan: true } => format!("{} Then scan again.", en_turn_and_walk(*clock, *steps)),
            Phrase::Explore { clock, steps, then_scan: false } => en_turn_and_walk(*clock, *steps),
            Phrase::Detour { clock, steps, then_scan } => {
                format!("Something is in the way. {}{}", en_turn_and_walk(*clock, *steps), if *then_scan { " Then scan again." } else { "" })
            }
            Phrase::ScanAgain => "Stop here and turn slowly to scan.".into(),
            Phrase::Checking { object } => format!("I may see the {}. Checking.", en_object(object)),
            Phrase::NotIt { object, label, walking_on } => {
                let then = if *walking_on { "" } else { " Keep scanning." };
                format!("That is {}, not the {}.{then}", en_with_article(label), en_object(object))
            }
            Phrase::Found { object, support, clock, steps, certain, way } => {
                let mut s = format!("{} found", capitalised(en_object(object)));
                match support {
                    Support::On(what) if !what.trim().is_empty() => s.push_str(&format!(", on {}", en_with_article(what))),
                    Support::Floor => s.push_str(", on the floor"),
                    Support::AtHeight(z) => s.push_str(&format!(", at {}", z.english())),
                    _ => {}
                }
                s.push_str(&format!(", {}, about {}.", en_at_clock(*clock), en_steps(*steps)));
                match way.map(hour) {
                    Some(12) => s.push_str(" To go round, start straight ahead."),
                    Some(h) => s.push_str(&format!(" To go round, turn to {h} o'clock.")),
                    None => {}
                }
                if !certain {
                    s.push_str(" I could not double-check it, so this is less certain.");
                }
                s
            }
            Phrase::CheckingUnavailable => "Object checking is not available. Identification is less certain.".into(),
            Phrase::TargetGone { object } => format!("The {} is no longer where it was. Searching again.", en_object(object)),
            Phrase::UserRejected { object } => format!("All right, that is not the {}. Turn slowly to scan; I will keep looking.", en_object(object)),
            Phrase::Surroundings { items } if items.is_empty() => Phrase::NothingAround.english(),
            Phrase::Surroundings { items } => {
                let parts: Vec<String> = items
                    .iter()
                    .map(|(label, clock, steps)| format!("{} {}, {}", en_with_article(label), en_at_clock(*clock), en_steps(*steps)))
                    .collect();
                format!("Around you: {}.", parts.join("; "))
            }
            Phrase::NothingAround => "I have not recognised anything yet. Turn slowly so I can look around.".into(),
            Phrase::ReachTurn { side } => format!("Turn a little to your {}.", en_side(*side)),
            Phrase::ReachContext { zone, posture } => {
                // Said once the user faces it, after "within reach, straight ahead": the height
                // is what is new. Every word here is heard before the hand may move, so it is
                // this and no more (the study's hand stages began with 13 s of height, route and
                // feel in one sentence: docs/study.md).
                let mut s = match zone {
                    Some(HeightZone::AboveHead) => "Above your head.".to_string(),
                    Some(z) => format!("At {}.", z.english()),
                    None => "It is in front of you.".to_string(),
                };
                match posture {
                    Some(Posture::Squat) => s.push_str(" Squat down."),
                    Some(Posture::BendOver) => s.push_str(" Bend forward."),
                    Some(Posture::ReachUp) => s.push_str(" Reach up."),
                    None => {}
                }
                s
            }
            Phrase::ReachFeel { anchors, relation, tactile } => {
                let mut s = en_touch_route(anchors, relation);
                if let Some((description, generic)) = tactile {
                    if !s.is_empty() {
                        s.push(' ');
                    }
                    s.push_str(&capitalised(&Phrase::Tactile { description: description.clone(), generic: *generic }.english()));
                    if !s.ends_with(['.', '!', '?']) {
                        s.push('.');
                    }
                }
                s
            }
            Phrase::TouchRoute { anchors, relation } => en_touch_route(anchors, relation),
            Phrase::Tactile { description, generic: true } => format!("Typically: {}", description.trim()),
            Phrase::Tactile { description, generic: false } => description.trim().to_string(),
            Phrase::HandCue(c) => en_hand_cue(c),
            Phrase::ShowHand => "I can't see your hand. Hold it out in front of you, below the phone.".into(),
            Phrase::HandOutOfView => "Your hand is out of my view there. Keep it at that height and feel around slowly.".into(),
            Phrase::ReachRetry { object } => {
                format!("I can't guide your hand to the {} from there. Hand down; I will guide it in again.", en_object(object))
            }
            Phrase::Reached { object } => format!("That is the {}.", en_object(object)),
            Phrase::NotFelt => "Not there yet. Hold your hand still; I will guide it again.".into(),
            Phrase::FeelAround => "It is right by your hand. Feel around it slowly.".into(),
            Phrase::MovedAway { object } => format!("You moved away from the {}. I will guide you back.", en_object(object)),
            Phrase::TutorialIntro { clock } => format!(
                "Clock directions tutorial. 12 o'clock is straight ahead, 3 o'clock to your right, 6 o'clock behind you, 9 o'clock to your left. When you face the direction I ask for, you hear a tone. Turn to {} o'clock.",
                hour(*clock)
            ),
            Phrase::TutorialTurn { clock } => format!("Turn to {} o'clock.", hour(*clock)),
            Phrase::TutorialMore { side } => format!("Keep turning to your {}.", en_side(*side)),
            Phrase::TutorialSkip => "Let's try another direction.".into(),
            Phrase::TutorialWalk { steps } => format!("Good. Now walk {} straight ahead. I will count down.", en_steps(*steps)),
            Phrase::TutorialCount { steps } => format!("{}.", said_steps(*steps)),
            Phrase::TutorialDone { faced, asked } => {
                format!("Stop. Well done. You found {faced} of {asked} directions. The tutorial is over. Say find and the name of an object.")
            }
            Phrase::TutorialNoRoom { faced, asked } => format!(
                "You found {faced} of {asked} directions. There is not enough free floor ahead to practise walking, so the tutorial ends here."
            ),
        }
    }

    /// Mandarin (zh-CN): 点钟方向 for clock hours, 步 for steps.
    fn mandarin(&self) -> String {
        match self {
            Phrase::Ready => "准备好了。请说出您要找的东西。".into(),
            Phrase::TrackingLost => "跟踪丢失。请站着别动，把手机对着房间。".into(),
            Phrase::TrackingLimited => "跟踪较弱，请慢慢移动。".into(),
            Phrase::TrackingRestored => "跟踪已恢复。".into(),
            Phrase::CameraStalled => "摄像头停止了。请站着别动。".into(),
            Phrase::CameraResumed => "摄像头恢复正常。".into(),
            Phrase::DepthLost => "我现在看不到障碍物。请慢慢走，用好盲杖。".into(),
            Phrase::DepthResumed => "又能看到障碍物了。".into(),
            Phrase::LookingFor { object } => format!("正在寻找{object}。请慢慢转身扫描房间。"),
            Phrase::Stopped => "已停止。".into(),
            Phrase::Paused => "已暂停。说“继续”以恢复。".into(),
            Phrase::Resumed => "继续。".into(),
            Phrase::NothingToRepeat => "还没有可以重复的内容。".into(),
            Phrase::NothingFoundYet => "我还没有找到任何东西。".into(),
            Phrase::NotUnderstood { heard } => format!("抱歉，我没听懂“{heard}”。"),
            Phrase::InputRejected => "传感器数据有误，引导可能不太可靠。".into(),
            Phrase::TurnTo { clock } if hour(*clock) == 12 => "正前方。".into(),
            Phrase::TurnTo { clock } => format!("转到{}点钟方向。", hour(*clock)),
            Phrase::TurnAndWalk { clock, steps } => format!("{}。", zh_turn_and_walk(*clock, *steps)),
            Phrase::WalkAhead { steps } => format!("向前直走{}。", zh_steps(*steps)),
            Phrase::StepsLeft { steps } => format!("还有{}。", zh_steps(*steps)),
            Phrase::ThenTurn { clock } if hour(*clock) == 12 => "然后继续直走。".into(),
            Phrase::ThenTurn { clock } => format!("然后转到{}点钟方向。", hour(*clock)),
            Phrase::ObstacleAhead { label, keep } => format!("前方有{}，请靠{}。", zh_label(label), zh_side(*keep)),
            Phrase::StopObstacle { label } => format!("停。正前方有{}。", zh_label(label)),
            Phrase::WrongWay { clock } if hour(*clock) == 12 => "方向错了，请向前直走。".into(),
            Phrase::WrongWay { clock } => format!("方向错了，请转回{}点钟方向。", hour(*clock)),
            Phrase::PassedTurn { clock } if hour(*clock) == 12 => "走过转弯处了，请向前直走。".into(),
            Phrase::PassedTurn { clock } => format!("走过转弯处了，请转到{}点钟方向。", hour(*clock)),
            Phrase::OffRoute { clock, steps } => format!("偏离路线了。{}。", zh_turn_and_walk(*clock, *steps)),
            Phrase::Arrived { object, clock } => format!("停。{}就在手边，{}。", zh_object(object), zh_at_clock(*clock)),
            Phrase::Unreachable { object, clock, steps } => format!(
                "{}旁边没有能站的空位。最近的位置在{}，{}。",
                zh_object(object),
                zh_at_clock(*clock),
                zh_steps(*steps)
            ),
            Phrase::NoRouteYet => "正在寻找路线。请慢慢转身。".into(),
            Phrase::UnmappedAhead => "前方还没有扫描到，请慢慢走。".into(),
            Phrase::DistanceMetres { metres, steps } => match metres_text(*metres) {
                Some(m) => format!("大约{m}米，{}。", zh_steps(*steps)),
                None => format!("大约{}。", zh_steps(*steps)),
            },
            Phrase::StillLooking => "还在寻找。请继续慢慢转身，或者往房间里走几步。".into(),
            Phrase::Explore { clock, steps, then_scan: true } => format!("{}，然后再扫描。", zh_turn_and_walk(*clock, *steps)),
            Phrase::Explore { clock, steps, then_scan: false } => format!("{}。", zh_turn_and_walk(*clock, *steps)),
            Phrase::Detour { clock, steps, then_scan } => {
                format!("前面有东西挡路。{}{}", zh_turn_and_walk(*clock, *steps), if *then_scan { "，然后再扫描。" } else { "。" })
            }
            Phrase::ScanAgain => "请停在这里，慢慢转身扫描。".into(),
            Phrase::Checking { object } => format!("可能看到了{}，正在确认。", zh_object(object)),
            Phrase::NotIt { object, label, walking_on } => {
                let then = if *walking_on { "" } else { "请继续扫描。" };
                format!("那是{}，不是{}。{then}", zh_noun(label), zh_object(object))
            }
            Phrase::Found { object, support, clock, steps, certain, way } => {
                let place = match support {
                    Support::On(what) if zh_name_known(what) => format!("在{}上，", zh_noun(what)),
                    Support::Floor => "在地上，".into(),
                    Support::AtHeight(z) => format!("在{}，", z.mandarin()),
                    _ => String::new(),
                };
                let mut s = format!("找到{}了，{}{}，大约{}。", zh_object(object), place, zh_at_clock(*clock), zh_steps(*steps));
                match way.map(hour) {
                    Some(12) => s.push_str("绕过去，请先向正前方走。"),
                    Some(h) => s.push_str(&format!("绕过去，请转到{h}点钟方向。")),
                    None => {}
                }
                if !certain {
                    s.push_str("无法再次确认，结果不太确定。");
                }
                s
            }
            Phrase::CheckingUnavailable => "物体确认服务不可用，识别结果不太确定。".into(),
            Phrase::TargetGone { object } => format!("{}已经不在原来的位置了。重新寻找。", zh_object(object)),
            Phrase::UserRejected { object } => format!("好的，那不是{}。请慢慢转身扫描，我继续找。", zh_object(object)),
            Phrase::Surroundings { items } if items.is_empty() => Phrase::NothingAround.mandarin(),
            Phrase::Surroundings { items } => {
                let parts: Vec<String> =
                    items.iter().map(|(label, clock, steps)| format!("{}在{}，{}", zh_noun(label), zh_at_clock(*clock), zh_steps(*steps))).collect();
                format!("您周围有：{}。", parts.join("；"))
            }
            Phrase::NothingAround => "还没有认出任何东西。请慢慢转身让我看看周围。".into(),
            Phrase::ReachTurn { side } => format!("向{}转一点。", zh_side(*side)),
            Phrase::ReachContext { zone, posture } => {
                let mut s = match zone {
                    Some(z) => format!("在{}。", z.mandarin()),
                    None => "它就在您前面。".to_string(),
                };
                match posture {
                    Some(Posture::Squat) => s.push_str("请蹲下。"),
                    Some(Posture::BendOver) => s.push_str("请弯腰。"),
                    Some(Posture::ReachUp) => s.push_str("请把手举高。"),
                    None => {}
                }
                s
            }
            Phrase::ReachFeel { anchors, relation, tactile } => {
                let ended = |s: &str| s.ends_with(['。', '！', '？', '.', '!', '?']);
                let mut s = Phrase::TouchRoute { anchors: anchors.clone(), relation: relation.clone() }.mandarin();
                if !s.is_empty() && !ended(&s) {
                    s.push('。');
                }
                if let Some((description, generic)) = tactile {
                    s.push_str(&Phrase::Tactile { description: description.clone(), generic: *generic }.mandarin());
                    if !ended(&s) {
                        s.push('。');
                    }
                }
                s
            }
            Phrase::TouchRoute { anchors, relation } => {
                let names: Vec<String> = anchors.iter().map(|a| zh_noun(a.trim_start_matches("the "))).collect();
                let mut s = match names.as_slice() {
                    [] => String::new(),
                    [one] => format!("先摸到{one}"),
                    [first, rest @ ..] => format!("先摸到{first}，再找{}", rest.join("，再找")),
                };
                if !relation.trim().is_empty() && !s.is_empty() {
                    s.push_str(&format!("（{}）", relation.trim()));
                }
                if s.is_empty() {
                    s
                } else {
                    format!("{s}。")
                }
            }
            Phrase::Tactile { description, generic: true } => format!("一般来说：{}", description.trim()),
            Phrase::Tactile { description, generic: false } => description.trim().to_string(),
            Phrase::HandCue(c) => zh_hand_cue(c),
            Phrase::ShowHand => "看不到您的手。请把手伸到手机前下方。".into(),
            Phrase::HandOutOfView => "您的手在我的视野外。请保持在那里，慢慢摸索。".into(),
            Phrase::ReachRetry { object } => format!("从那里引导不到{}。请把手放下，我重新引导您。", zh_object(object)),
            Phrase::Reached { object } => format!("这就是{}。", zh_object(object)),
            Phrase::NotFelt => "还没摸到。手先别动，我再引导您。".into(),
            Phrase::FeelAround => "它就在您手边。请在手的周围慢慢摸一摸。".into(),
            Phrase::MovedAway { object } => format!("您离开了{}，我带您回去。", zh_object(object)),
            Phrase::TutorialIntro { clock } => {
                format!("钟点方向练习。12点钟是正前方，3点钟在右边，6点钟在身后，9点钟在左边。面对我说的方向时，您会听到提示音。转到{}点钟方向。", hour(*clock))
            }
            Phrase::TutorialTurn { clock } => format!("转到{}点钟方向。", hour(*clock)),
            Phrase::TutorialMore { side } => format!("继续向{}转。", zh_side(*side)),
            Phrase::TutorialSkip => "我们换一个方向。".into(),
            Phrase::TutorialWalk { steps } => format!("很好。现在向前直走{}，我来倒数。", zh_steps(*steps)),
            Phrase::TutorialCount { steps } => format!("{}。", said_steps(*steps)),
            Phrase::TutorialDone { faced, asked } => format!("停。做得很好。{asked}个方向您找到了{faced}个。练习结束。请说“帮我找”加物品名称。"),
            Phrase::TutorialNoRoom { faced, asked } => format!("{asked}个方向您找到了{faced}个。前方空地不够，不练习走路，练习到此结束。"),
        }
    }
}

/// A clock hour in 1..=12: 0 and 12 both mean straight ahead; larger values wrap.
pub fn hour(clock: u8) -> u8 {
    match clock % 12 {
        0 => 12,
        h => h,
    }
}

/// Step counts are never said as zero: the step formula floors at one.
fn said_steps(steps: u32) -> u32 {
    steps.max(1)
}

fn en_steps(steps: u32) -> String {
    match said_steps(steps) {
        1 => "1 step".into(),
        n => format!("{n} steps"),
    }
}

fn en_walk_ahead(steps: u32) -> String {
    format!("Straight ahead, {}.", en_steps(steps))
}

fn en_turn_sentence(clock: u8) -> String {
    match hour(clock) {
        12 => "Straight ahead.".into(),
        h => format!("Turn to {h} o'clock."),
    }
}

fn en_turn_and_walk(clock: u8, steps: u32) -> String {
    match hour(clock) {
        12 => format!("Walk {} straight ahead.", en_steps(steps)),
        h => format!("Turn to {h} o'clock. Walk {}.", en_steps(steps)),
    }
}

fn en_at_clock(clock: u8) -> String {
    match hour(clock) {
        12 => "straight ahead".into(),
        h => format!("at {h} o'clock"),
    }
}

fn en_side(side: Side) -> &'static str {
    match side {
        Side::Left => "left",
        Side::Right => "right",
    }
}

/// An obstacle label as the sentence subject; a missing or blank label becomes "Something".
fn en_label(label: &Option<String>) -> String {
    clean_label(label).map_or_else(|| "Something".into(), capitalised)
}

/// "Find the table edge, then the thermos cup, about 2 palms in from the edge."
fn en_touch_route(anchors: &[String], relation: &str) -> String {
    let named: Vec<String> = anchors
        .iter()
        .map(|a| a.trim())
        .filter(|a| !a.is_empty())
        .map(|a| if ["the ", "a ", "an ", "your "].iter().any(|p| a.to_lowercase().starts_with(p)) { a.to_string() } else { format!("the {a}") })
        .collect();
    let mut s = match named.as_slice() {
        [] => return String::new(),
        [one] => format!("Find {one}"),
        [first, rest @ ..] => format!("Find {first}, then {}", rest.join(", then ")),
    };
    if !relation.trim().is_empty() {
        s.push_str(&format!(", {}", relation.trim()));
    }
    format!("{s}.")
}

fn en_amount(a: crate::reach::guide::Amount) -> String {
    use crate::reach::guide::Amount;
    let (n, unit) = match a {
        Amount::Palms(n) => (n, "palm"),
        Amount::Forearms(n) => (n, "forearm"),
    };
    let word = match n {
        1 => "one".to_string(),
        2 => "two".to_string(),
        3 => "three".to_string(),
        n => n.to_string(),
    };
    format!("{word} {unit}{}", if n == 1 { "" } else { "s" })
}

/// "Two palms to your left, one palm lower, one forearm ahead."
fn en_hand_cue(c: &crate::reach::guide::HandCue) -> String {
    use crate::reach::guide::{Along, Vertical};
    let mut parts = Vec::new();
    if let Some((side, a)) = c.lateral {
        parts.push(format!("{} to your {}", en_amount(a), en_side(side)));
    }
    if let Some((v, a)) = c.vertical {
        parts.push(format!("{} {}", en_amount(a), if v == Vertical::Up { "higher" } else { "lower" }));
    }
    if let Some((along, a)) = c.forward {
        parts.push(format!("{} {}", en_amount(a), if along == Along::Ahead { "ahead" } else { "closer to you" }));
    }
    if parts.is_empty() {
        return "Right there.".into();
    }
    format!("{}.", capitalised(&parts.join(", ")))
}

fn zh_amount(a: crate::reach::guide::Amount) -> String {
    use crate::reach::guide::Amount;
    let (n, unit) = match a {
        Amount::Palms(n) => (n, "个手掌"),
        Amount::Forearms(n) => (n, "个小臂"),
    };
    let num = if n == 2 { "两".to_string() } else { n.to_string() };
    format!("{num}{unit}")
}

fn zh_hand_cue(c: &crate::reach::guide::HandCue) -> String {
    use crate::reach::guide::{Along, Vertical};
    let mut parts = Vec::new();
    if let Some((side, a)) = c.lateral {
        parts.push(format!("向{}{}", zh_side(side), zh_amount(a)));
    }
    if let Some((v, a)) = c.vertical {
        parts.push(format!("{}{}", if v == Vertical::Up { "抬高" } else { "放低" }, zh_amount(a)));
    }
    if let Some((along, a)) = c.forward {
        parts.push(format!("{}{}", if along == Along::Ahead { "向前" } else { "往回收" }, zh_amount(a)));
    }
    if parts.is_empty() {
        return "就在这里。".into();
    }
    format!("{}。", parts.join("，"))
}

/// "a cup", "an apple", "the floor" stays; labels that already start with an article keep it.
fn en_with_article(label: &str) -> String {
    let l = label.trim();
    if l.is_empty() {
        return "something".into();
    }
    let lower = l.to_lowercase();
    if ["a ", "an ", "the ", "some "].iter().any(|a| lower.starts_with(a)) || lower.ends_with('s') && !lower.ends_with("ss") {
        return l.to_string();
    }
    let vowel = lower.starts_with(['a', 'e', 'i', 'o', 'u']);
    format!("{} {l}", if vowel { "an" } else { "a" })
}

/// Whether the Mandarin catalogue or the knowledge base has a name for it (else it is left out
/// of a Mandarin sentence rather than said in English).
fn zh_name_known(label: &str) -> bool {
    let key = label.trim().to_lowercase();
    ZH_NOUNS.iter().any(|(en, _)| *en == key) || crate::ground::vocab::zh_name(label).is_some()
}

fn en_object(object: &str) -> &str {
    match object.trim() {
        "" => "object",
        o => o,
    }
}

fn clean_label(label: &Option<String>) -> Option<&str> {
    label.as_deref().map(str::trim).filter(|l| !l.is_empty())
}

fn capitalised(s: &str) -> String {
    let mut chars = s.chars();
    match chars.next() {
        Some(first) => first.to_uppercase().chain(chars).collect(),
        None => String::new(),
    }
}

/// Metres to one decimal without a trailing ".0"; `None` when the value cannot be said.
fn metres_text(metres: f32) -> Option<String> {
    if !metres.is_finite() || metres < 0.0 {
        return None;
    }
    let text = format!("{:.1}", metres);
    Some(text.strip_suffix(".0").map_or(text.clone(), str::to_string))
}

/// Mandarin counts two of something as 两, not 二 ("走两步"); TTS voices read "2步" as 二步.
fn zh_steps(steps: u32) -> String {
    match said_steps(steps) {
        2 => "两步".into(),
        n => format!("{n}步"),
    }
}

fn zh_turn_and_walk(clock: u8, steps: u32) -> String {
    match hour(clock) {
        12 => format!("向前直走{}", zh_steps(steps)),
        h => format!("转到{h}点钟方向，走{}", zh_steps(steps)),
    }
}

fn zh_at_clock(clock: u8) -> String {
    match hour(clock) {
        12 => "正前方".into(),
        h => format!("{h}点钟方向"),
    }
}

fn zh_side(side: Side) -> &'static str {
    match side {
        Side::Left => "左",
        Side::Right => "右",
    }
}

/// A missing or blank obstacle label becomes 障碍物 ("an obstacle").
fn zh_label(label: &Option<String>) -> String {
    clean_label(label).map_or_else(|| "障碍物".into(), zh_noun)
}

fn zh_object(object: &str) -> String {
    match object.trim() {
        "" => "目标".into(),
        o => zh_noun(o),
    }
}

/// Detector labels arrive in English; common indoor ones are said in Mandarin. Anything else
/// (including names the user spoke in Mandarin) is kept as it is rather than dropped.
fn zh_noun(label: &str) -> String {
    let key = label.trim().to_lowercase();
    match ZH_NOUNS.iter().find(|(en, _)| *en == key) {
        Some((_, zh)) => zh.to_string(),
        None => crate::ground::vocab::zh_name(label).map_or_else(|| label.trim().to_string(), str::to_string),
    }
}

const ZH_NOUNS: &[(&str, &str)] = &[
    ("chair", "椅子"),
    ("table", "桌子"),
    ("desk", "桌子"),
    ("dining table", "餐桌"),
    ("billiard table", "台球桌"),
    ("sofa", "沙发"),
    ("couch", "沙发"),
    ("bench", "长椅"),
    ("stool", "凳子"),
    ("bed", "床"),
    ("door", "门"),
    ("wall", "墙"),
    ("person", "人"),
    ("cabinet", "柜子"),
    ("shelf", "架子"),
    ("rack", "架子"),
    ("storage rack", "置物架"),
    ("whiteboard", "白板"),
    ("box", "箱子"),
    ("bag", "包"),
    ("backpack", "背包"),
    ("suitcase", "行李箱"),
    ("trash can", "垃圾桶"),
    ("potted plant", "盆栽"),
    ("plant", "植物"),
    ("tv", "电视"),
    ("refrigerator", "冰箱"),
    ("stairs", "楼梯"),
    ("bottle", "瓶子"),
    ("water bottle", "水瓶"),
    ("cup", "杯子"),
    ("mug", "马克杯"),
    ("thermos", "保温杯"),
    ("thermos cup", "保温杯"),
    ("cell phone", "手机"),
    ("phone", "手机"),
    ("keys", "钥匙"),
    ("remote", "遥控器"),
    ("book", "书"),
    ("laptop", "笔记本电脑"),
];

#[cfg(test)]
mod tests {
    #[test]
    fn cues_carry_what_the_words_ask_for() {
        use crate::output::{BodyMeasure, BodyUnit, Cue};
        use crate::reach::guide::{Along, Amount, HandCue, Vertical};
        assert_eq!(Phrase::TurnAndWalk { clock: 14, steps: 4 }.cue(), Some(Cue::Walk { clock: 2, steps: 4 }), "hours wrap as they are said");
        assert_eq!(Phrase::WalkAhead { steps: 0 }.cue(), Some(Cue::Walk { clock: 12, steps: 1 }), "steps below one are said as one");
        assert_eq!(Phrase::WrongWay { clock: 9 }.cue(), Some(Cue::Turn { clock: 9 }));
        assert_eq!(Phrase::StopObstacle { label: None }.cue(), Some(Cue::Stop));
        assert_eq!(Phrase::StillLooking.cue(), Some(Cue::Scan { or_move: true }));
        let hand = HandCue { lateral: Some((Side::Left, Amount::Palms(2))), vertical: Some((Vertical::Down, Amount::Forearms(1))), forward: None };
        assert_eq!(
            Phrase::HandCue(hand).cue(),
            Some(Cue::Hand {
                right: Some(BodyMeasure { count: -2, unit: BodyUnit::Palm }),
                up: Some(BodyMeasure { count: -1, unit: BodyUnit::Forearm }),
                forward: None
            })
        );
        let back = HandCue { lateral: None, vertical: None, forward: Some((Along::Back, Amount::Palms(1))) };
        assert_eq!(Phrase::HandCue(back.clone()).cue(), Some(Cue::Hand { right: None, up: None, forward: Some(BodyMeasure { count: -1, unit: BodyUnit::Palm }) }));
        assert_eq!(Phrase::HandCue(back.clone()).text(Language::English), "One palm closer to you.");
        assert_eq!(Phrase::HandCue(back).text(Language::Mandarin), "往回收1个手掌。");
        let ahead = HandCue { lateral: Some((Side::Left, Amount::Palms(2))), vertical: None, forward: Some((Along::Ahead, Amount::Forearms(1))) };
        assert_eq!(Phrase::HandCue(ahead).text(Language::English), "Two palms to your left, one forearm ahead.");
        assert_eq!(Phrase::TrackingRestored.cue(), None, "status asks for nothing");
        let json = serde_json::to_string(&Phrase::Found { object: "cup".into(), support: Support::Floor, clock: 2, steps: 9, certain: true, way: None }.cue()).unwrap_or_default();
        assert_eq!(json, r#"{"kind":"found","clock":2,"steps":9}"#);
        // Round the table: the object at 10 o'clock, the way from 4 o'clock. The turn asked for is the way's.
        let round = Phrase::Found { object: "cup".into(), support: Support::On("folding chair".into()), clock: 10, steps: 2, certain: true, way: Some(4) };
        assert_eq!(round.text(Language::English), "Cup found, on a folding chair, at 10 o'clock, about 2 steps. To go round, turn to 4 o'clock.");
        assert!(round.text(Language::Mandarin).ends_with("绕过去，请转到4点钟方向。"), "{}", round.text(Language::Mandarin));
        assert_eq!(round.cue(), Some(Cue::Found { clock: 4, steps: 2 }));
    }

    use super::*;

    fn en(p: Phrase) -> String {
        p.text(Language::English)
    }
    fn zh(p: Phrase) -> String {
        p.text(Language::Mandarin)
    }
    fn label(s: &str) -> Option<String> {
        Some(s.to_string())
    }

    #[test]
    fn session_phrases_are_unchanged() {
        // Golden transcripts depend on these exact strings.
        assert_eq!(en(Phrase::Ready), "Ready. Say what you are looking for.");
        assert_eq!(en(Phrase::Stopped), "Stopped.");
        assert_eq!(zh(Phrase::Paused), "已暂停。说“继续”以恢复。");
        assert_eq!(en(Phrase::LookingFor { object: "cup".into() }), "Looking for the cup. Turn slowly to scan the room.");
        assert_eq!(zh(Phrase::InputRejected), "传感器数据有误，引导可能不太可靠。");
    }

    #[test]
    fn turn_and_walk_in_both_languages() {
        assert_eq!(en(Phrase::TurnAndWalk { clock: 2, steps: 4 }), "Turn to 2 o'clock. Walk 4 steps.");
        assert_eq!(zh(Phrase::TurnAndWalk { clock: 2, steps: 4 }), "转到2点钟方向，走4步。");
        assert_eq!(en(Phrase::TurnTo { clock: 10 }), "Turn to 10 o'clock.");
        assert_eq!(zh(Phrase::TurnTo { clock: 10 }), "转到10点钟方向。");
    }

    #[test]
    fn twelve_o_clock_is_straight_ahead() {
        assert_eq!(en(Phrase::TurnAndWalk { clock: 12, steps: 4 }), "Straight ahead, 4 steps.");
        assert_eq!(en(Phrase::WalkAhead { steps: 4 }), "Straight ahead, 4 steps.");
        assert_eq!(zh(Phrase::WalkAhead { steps: 4 }), "向前直走4步。");
        assert_eq!(en(Phrase::TurnTo { clock: 12 }), "Straight ahead.");
        assert_eq!(en(Phrase::TurnTo { clock: 0 }), "Straight ahead.");
        assert_eq!(en(Phrase::ThenTurn { clock: 12 }), "Then keep straight on.");
        assert_eq!(zh(Phrase::ThenTurn { clock: 12 }), "然后继续直走。");
        assert_eq!(en(Phrase::WrongWay { clock: 12 }), "Wrong way. Go straight ahead.");
    }

    #[test]
    fn clock_hours_wrap() {
        assert_eq!(hour(0), 12);
        assert_eq!(hour(12), 12);
        assert_eq!(hour(13), 1);
        assert_eq!(hour(255), 3);
        assert_eq!(en(Phrase::TurnTo { clock: 14 }), "Turn to 2 o'clock.");
    }

    #[test]
    fn steps_singular_plural_and_floor() {
        assert_eq!(en(Phrase::StepsLeft { steps: 1 }), "1 more step.");
        assert_eq!(en(Phrase::StepsLeft { steps: 3 }), "3 more steps.");
        assert_eq!(en(Phrase::StepsLeft { steps: 0 }), "1 more step.");
        assert_eq!(en(Phrase::WalkAhead { steps: 1 }), "Straight ahead, 1 step.");
        assert_eq!(en(Phrase::TurnAndWalk { clock: 3, steps: 1 }), "Turn to 3 o'clock. Walk 1 step.");
        assert_eq!(zh(Phrase::StepsLeft { steps: 3 }), "还有3步。");
        assert_eq!(zh(Phrase::StepsLeft { steps: 2 }), "还有两步。");
        assert_eq!(zh(Phrase::StepsLeft { steps: 1 }), "还有1步。");
    }

    #[test]
    fn then_turn() {
        assert_eq!(en(Phrase::ThenTurn { clock: 9 }), "Then turn to 9 o'clock.");
        assert_eq!(zh(Phrase::ThenTurn { clock: 9 }), "然后转到9点钟方向。");
    }

    #[test]
    fn obstacles_with_known_unknown_and_missing_labels() {
        assert_eq!(en(Phrase::ObstacleAhead { label: label("chair"), keep: Side::Left }), "Chair ahead, keep left.");
        assert_eq!(zh(Phrase::ObstacleAhead { label: label("chair"), keep: Side::Left }), "前方有椅子，请靠左。");
        assert_eq!(en(Phrase::ObstacleAhead { label: None, keep: Side::Right }), "Something ahead, keep right.");
        assert_eq!(zh(Phrase::ObstacleAhead { label: None, keep: Side::Right }), "前方有障碍物，请靠右。");
        // A blank label is no label.
        assert_eq!(en(Phrase::ObstacleAhead { label: label("  "), keep: Side::Left }), "Something ahead, keep left.");
        // A label outside the table is kept rather than dropped.
        assert_eq!(en(Phrase::ObstacleAhead { label: label("ottoman"), keep: Side::Left }), "Ottoman ahead, keep left.");
        assert_eq!(zh(Phrase::ObstacleAhead { label: label("ottoman"), keep: Side::Left }), "前方有ottoman，请靠左。");
        assert_eq!(zh(Phrase::ObstacleAhead { label: label("Dining Table"), keep: Side::Left }), "前方有餐桌，请靠左。");
        assert_eq!(zh(Phrase::ObstacleAhead { label: label("鞋柜"), keep: Side::Right }), "前方有鞋柜，请靠右。");
    }

    #[test]
    fn stop_obstacle() {
        assert_eq!(en(Phrase::StopObstacle { label: label("chair") }), "Stop. Chair right in front of you.");
        assert_eq!(en(Phrase::StopObstacle { label: None }), "Stop. Something is right in front of you.");
        assert_eq!(zh(Phrase::StopObstacle { label: label("chair") }), "停。正前方有椅子。");
        assert_eq!(zh(Phrase::StopObstacle { label: None }), "停。正前方有障碍物。");
    }

    #[test]
    fn corrections() {
        assert_eq!(en(Phrase::WrongWay { clock: 4 }), "Wrong way. Turn back to 4 o'clock.");
        assert_eq!(zh(Phrase::WrongWay { clock: 4 }), "方向错了，请转回4点钟方向。");
        assert_eq!(en(Phrase::PassedTurn { clock: 9 }), "You passed the turn. Turn to 9 o'clock.");
        assert_eq!(zh(Phrase::PassedTurn { clock: 9 }), "走过转弯处了，请转到9点钟方向。");
        assert_eq!(en(Phrase::OffRoute { clock: 3, steps: 2 }), "Off the path. Turn to 3 o'clock. Walk 2 steps.");
        assert_eq!(zh(Phrase::OffRoute { clock: 3, steps: 2 }), "偏离路线了。转到3点钟方向，走两步。");
        assert_eq!(en(Phrase::OffRoute { clock: 12, steps: 1 }), "Off the path. Walk 1 step straight ahead.");
        assert_eq!(zh(Phrase::OffRoute { clock: 12, steps: 5 }), "偏离路线了。向前直走5步。");
    }

    #[test]
    fn arrived_and_unreachable() {
        let arrived = Phrase::Arrived { object: "thermos cup".into(), clock: 1 };
        assert_eq!(en(arrived.clone()), "Stop. The thermos cup is within reach, at 1 o'clock.");
        assert_eq!(zh(arrived), "停。保温杯就在手边，1点钟方向。");
        assert_eq!(zh(Phrase::Arrived { object: "保温杯".into(), clock: 12 }), "停。保温杯就在手边，正前方。");
        assert_eq!(en(Phrase::Arrived { object: " ".into(), clock: 12 }), "Stop. The object is within reach, straight ahead.");
        let unreachable = Phrase::Unreachable { object: "bottle".into(), clock: 2, steps: 3 };
        assert_eq!(
            en(unreachable.clone()),
            "The bottle can't be reached directly. The closest spot is at 2 o'clock, 3 steps away."
        );
        assert_eq!(zh(unreachable), "瓶子旁边没有能站的空位。最近的位置在2点钟方向，3步。");
    }

    #[test]
    fn searching_and_mapping_notices() {
        assert_eq!(en(Phrase::NoRouteYet), "Looking for a way there. Turn slowly.");
        assert_eq!(en(Phrase::UnmappedAhead), "The way ahead isn't mapped yet. Walk slowly.");
        assert_eq!(zh(Phrase::NoRouteYet), "正在寻找路线。请慢慢转身。");
        assert_eq!(zh(Phrase::UnmappedAhead), "前方还没有扫描到，请慢慢走。");
        assert_eq!(en(Phrase::Explore { clock: 2, steps: 4, then_scan: true }), "Turn to 2 o'clock. Walk 4 steps. Then scan again.");
        assert_eq!(zh(Phrase::Explore { clock: 12, steps: 3, then_scan: true }), "向前直走3步，然后再扫描。");
        assert_eq!(en(Phrase::Explore { clock: 3, steps: 5, then_scan: false }), "Turn to 3 o'clock. Walk 5 steps.");
        assert_eq!(zh(Phrase::Explore { clock: 3, steps: 5, then_scan: false }), "转到3点钟方向，走5步。");
        assert_eq!(en(Phrase::Detour { clock: 9, steps: 2, then_scan: false }), "Something is in the way. Turn to 9 o'clock. Walk 2 steps.");
        assert_eq!(en(Phrase::Detour { clock: 3, steps: 1, then_scan: true }), "Something is in the way. Turn to 3 o'clock. Walk 1 step. Then scan again.");
        assert_eq!(zh(Phrase::Detour { clock: 9, steps: 2, then_scan: false }), "前面有东西挡路。转到9点钟方向，走两步。");
        assert_eq!(en(Phrase::ScanAgain), "Stop here and turn slowly to scan.");
        // On an exploration leg a rejected candidate does not stop the walk.
        let not_it = |walking_on| Phrase::NotIt { object: "thermos cup".into(), label: "paper cup".into(), walking_on };
        assert_eq!(en(not_it(false)), "That is a paper cup, not the thermos cup. Keep scanning.");
        assert_eq!(not_it(false).cue(), Some(Cue::Scan { or_move: false }));
        assert_eq!(en(not_it(true)), "That is a paper cup, not the thermos cup.");
        assert_eq!(not_it(true).cue(), None);
        assert!(!zh(not_it(true)).contains("扫描"));
    }

    #[test]
    fn metres_only_in_distance_answer() {
        assert_eq!(en(Phrase::DistanceMetres { metres: 2.54, steps: 4 }), "About 2.5 metres, 4 steps.");
        assert_eq!(en(Phrase::DistanceMetres { metres: 1.0, steps: 2 }), "About 1 metre, 2 steps.");
        assert_eq!(en(Phrase::DistanceMetres { metres: 3.0, steps: 5 }), "About 3 metres, 5 steps.");
        assert_eq!(en(Phrase::DistanceMetres { metres: f32::NAN, steps: 5 }), "About 5 steps.");
        assert_eq!(en(Phrase::DistanceMetres { metres: -1.0, steps: 1 }), "About 1 step.");
        assert_eq!(zh(Phrase::DistanceMetres { metres: 2.54, steps: 4 }), "大约2.5米，4步。");
        assert_eq!(zh(Phrase::DistanceMetres { metres: f32::INFINITY, steps: 2 }), "大约两步。");
    }

    #[test]
    fn no_guidance_phrase_says_metres() {
        let phrases = [
            Phrase::TurnTo { clock: 2 },
            Phrase::TurnAndWalk { clock: 2, steps: 4 },
            Phrase::WalkAhead { steps: 4 },
            Phrase::StepsLeft { steps: 4 },
            Phrase::ThenTurn { clock: 2 },
            Phrase::ObstacleAhead { label: None, keep: Side::Left },
            Phrase::StopObstacle { label: None },
            Phrase::WrongWay { clock: 2 },
            Phrase::PassedTurn { clock: 2 },
            Phrase::OffRoute { clock: 2, steps: 4 },
            Phrase::Explore { clock: 2, steps: 4, then_scan: true },
            Phrase::Explore { clock: 2, steps: 4, then_scan: false },
            Phrase::ScanAgain,
            Phrase::Arrived { object: "cup".into(), clock: 2 },
            Phrase::Unreachable { object: "cup".into(), clock: 2, steps: 4 },
            Phrase::NoRouteYet,
            Phrase::UnmappedAhead,
        ];
        for p in phrases {
            let (e, z) = (en(p.clone()), zh(p.clone()));
            assert!(!e.contains("metre") && !e.contains("meter"), "{e}");
            assert!(!z.contains('米'), "{z}");
            assert!(!e.is_empty() && !z.is_empty());
        }
    }

    #[test]
    fn the_hand_stage_says_the_height_alone_then_the_route_and_the_feel_in_few_words() {
        let context = |zone, posture| Phrase::ReachContext { zone, posture };
        assert_eq!(en(context(Some(HeightZone::Waist), None)), "At waist height.");
        assert_eq!(en(context(Some(HeightZone::Knee), Some(Posture::Squat))), "At knee height. Squat down.");
        assert_eq!(en(context(Some(HeightZone::AboveHead), Some(Posture::ReachUp))), "Above your head. Reach up.");
        assert_eq!(en(context(None, None)), "It is in front of you.");
        assert_eq!(zh(context(Some(HeightZone::Knee), Some(Posture::Squat))), "在膝盖高度。请蹲下。");
        let feel = |anchors: &[&str], tactile: Option<&str>| Phrase::ReachFeel {
            anchors: anchors.iter().map(|a| a.to_string()).collect(),
            relation: if anchors.is_empty() { String::new() } else { "about 2 palms in from the edge".into() },
            tactile: tactile.map(|t| (t.to_string(), false)),
        };
        assert_eq!(
            en(feel(&["table edge", "the thermos cup"], Some("cool smooth metal"))),
            "Find the table edge, then the thermos cup, about 2 palms in from the edge. Cool smooth metal."
        );
        assert_eq!(en(feel(&[], Some("cool smooth metal"))), "Cool smooth metal.", "the route heard already: the feel alone");
        assert_eq!(zh(feel(&["table edge", "the thermos cup"], Some("冰凉光滑的金属"))), format!("{}冰凉光滑的金属。", Phrase::TouchRoute { anchors: vec!["table edge".into(), "the thermos cup".into()], relation: "about 2 palms in from the edge".into() }.mandarin()));
        assert_eq!(zh(feel(&[], Some("冰凉光滑的金属"))), "冰凉光滑的金属。");
    }
}
