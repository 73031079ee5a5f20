//! Everything the engine tells the host, drained with `Engine::poll_output`.

use serde::{Deserialize, Serialize};

use crate::{Language, TrackingState};

/// An output stamped with the session time of the input or timeout that produced it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Emitted {
    pub t_s: f64,
    pub output: Output,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum Output {
    /// Something to say. The host speaks it (or sends it to the screen reader's live region).
    Utterance(Utterance),
    /// Something went wrong with the input or the sensors. Always paired with an utterance when
    /// the user needs to act.
    Warning(Warning),
    TrackingChanged { from: TrackingState, to: TrackingState },
    StageChanged { from: Stage, to: Stage },
    /// Ask the vision LLM (the host resolves the views to images and speaks HTTP); answer with
    /// `Input::LlmReply` or `Input::LlmError` carrying the same id.
    LlmRequest(crate::ground::LlmRequest),
    /// Abandon a request: its answer is no longer wanted (it would be dropped).
    LlmCancel { id: u64 },
    /// A target is locked: a world-frame box (gravity +y) the guidance now steers to.
    TargetLocked(TargetLock),
    /// The lock was released.
    TargetReleased { reason: ReleaseReason },
    /// Play a short tone (the host's earcons): the clock-direction tutorial's "you face it",
    /// a counted step and "complete".
    Earcon { kind: crate::guide::tutorial::EarconKind },
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TargetLock {
    pub label: String,
    pub min_m: [f32; 3],
    pub max_m: [f32; 3],
    /// How it was locked: `grounded` (detections and voting) or `pinned` (by the host).
    pub source: LockSource,
    /// Whether the LLM confirmed it (false: offline identification, said to be less certain).
    pub certain: bool,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub entity_id: Option<u32>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LockSource {
    Grounded,
    Pinned,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ReleaseReason {
    /// The depth camera saw that the object is not there.
    Contradicted,
    /// The user asked for something else, or stopped.
    Cancelled,
    /// The user said it is not what they asked for ("that's not it").
    RejectedByUser,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Utterance {
    pub text: String,
    pub language: Language,
    pub priority: Priority,
    /// Whether the host should cut off whatever it is saying.
    pub interrupt: bool,
    /// What the sentence asks the user to do, for whatever acts on it without reading words
    /// (earcons and haptics, the study's simulated walker). `None`: nothing to do (status).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cue: Option<Cue>,
}

/// The action an utterance asks for, in the same body-relative terms it says: clock hours from
/// the current facing (12 = ahead), the user's own steps, palms and forearms.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Cue {
    /// Turn slowly on the spot to scan; `or_move`: or take a few steps into the room.
    Scan { or_move: bool },
    /// Turn to face this clock hour.
    Turn { clock: u8 },
    /// Face this clock hour (12: as you are) and walk this many steps.
    Walk { clock: u8, steps: u32 },
    /// The target was found there.
    Found { clock: u8, steps: u32 },
    /// Stop now (an obstacle right ahead).
    Stop,
    /// An obstacle ahead: pass it on this side.
    Keep { side: crate::phrase::Side },
    /// Within reach of the target, which is at this clock hour.
    Arrived { clock: u8 },
    /// Turn the body a little to this side to face the target.
    ReachTurn { side: crate::phrase::Side },
    /// Where the object is in height, and the posture to take for it.
    Posture {
        #[serde(default, skip_serializing_if = "Option::is_none")]
        zone: Option<crate::phrase::HeightZone>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        posture: Option<crate::phrase::Posture>,
    },
    /// Move the hand: signed counts (right, up, forward positive) in the user's own units.
    Hand {
        #[serde(default, skip_serializing_if = "Option::is_none")]
        right: Option<BodyMeasure>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        up: Option<BodyMeasure>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        forward: Option<BodyMeasure>,
    },
    /// Hold the hand up in front of the chest camera.
    ShowHand,
    /// The hand did not find it; the guidance starts over from the feet.
    Retry,
    /// The hand is on the target.
    Reached,
    /// Feel around where the hand is: the object is within a palm of it.
    FeelAround,
}

/// A signed length in palms or forearms of the user's own body.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct BodyMeasure {
    pub count: i32,
    pub unit: BodyUnit,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BodyUnit {
    Palm,
    Forearm,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Priority {
    Info,
    Guidance,
    Warning,
    Urgent,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Warning {
    /// Stable code (`time_went_backwards`, `camera_stalled`, ...).
    pub code: String,
    pub message: String,
    /// The kind of input it concerns, when it concerns one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub input: Option<String>,
}

/// Where the task stands. Later stages (walking, reaching) extend this.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Stage {
    /// Waiting for the user to say what to find.
    Idle,
    /// A target has been requested; the user scans the room.
    Searching,
    /// Guidance paused by the user; nothing is said until they resume.
    Paused,
    /// A target is locked: guiding the user on foot to a standing spot within reach.
    Walking,
    /// The user stands within reach: the hand stage takes over.
    Reaching,
    /// The hand touched the target and it was confirmed: the task is done.
    Done,
    /// The clock-direction tutorial is running.
    Tutorial,
}
