//! What kind of thing is being said, and the phrase that says it.

use crate::output::Priority;
use crate::phrase::Phrase;

/// Why something is said. Decides priority, the gap before it and whether it interrupts.
/// Declared lowest first so that `Ord` agrees with [`Priority`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum SpeechClass {
    /// Answers and context ("About 3 metres, 5 steps."): said when nothing else is waiting.
    Description,
    /// Where to go next and how far ("Turn to 2 o'clock. Walk 4 steps.", "3 more steps.").
    Progress,
    /// The user is going wrong and must change what they do now ("Wrong way. ...").
    Correction,
    /// Danger: said at once and cuts off whatever is being said.
    Safety,
}

impl SpeechClass {
    /// Every class, the most important first: the order in which pending items are considered.
    pub const HIGHEST_FIRST: [SpeechClass; 4] =
        [SpeechClass::Safety, SpeechClass::Correction, SpeechClass::Progress, SpeechClass::Description];

    pub fn priority(self) -> Priority {
        match self {
            SpeechClass::Safety => Priority::Urgent,
            SpeechClass::Correction => Priority::Warning,
            SpeechClass::Progress => Priority::Guidance,
            SpeechClass::Description => Priority::Info,
        }
    }

    /// Slot of this class in per-class arrays.
    pub(super) fn index(self) -> usize {
        match self {
            SpeechClass::Description => 0,
            SpeechClass::Progress => 1,
            SpeechClass::Correction => 2,
            SpeechClass::Safety => 3,
        }
    }

    /// The class a phrase normally belongs to; stages may pick another one when they know better.
    pub fn for_phrase(phrase: &Phrase) -> SpeechClass {
        match phrase {
            // Walking on is dangerous, or the user asked for silence and must hear it take effect.
            Phrase::StopObstacle { .. }
            | Phrase::TrackingLost
            | Phrase::CameraStalled
            | Phrase::Stopped
            | Phrase::Paused
            // The hand is on it: stop moving it and take the object; no later warning may
            // displace this.
            | Phrase::Reached { .. } => SpeechClass::Safety,
            // The user must change what they are doing within a step.
            Phrase::WrongWay { .. }
            | Phrase::PassedTurn { .. }
            | Phrase::OffRoute { .. }
            | Phrase::ObstacleAhead { .. }
            | Phrase::Arrived { .. }
            | Phrase::UnmappedAhead
            | Phrase::TrackingLimited
            | Phrase::DepthLost
            | Phrase::InputRejected
            | Phrase::Found { .. }
            | Phrase::TargetGone { .. }
            | Phrase::UserRejected { .. }
            | Phrase::ReachRetry { .. }
            | Phrase::NotFelt
            | Phrase::MovedAway { .. }
            // Tutorial prompts answer what the user just did (a turn, a step): said at once.
            | Phrase::TutorialTurn { .. }
            | Phrase::TutorialMore { .. }
            | Phrase::TutorialSkip
            | Phrase::TutorialWalk { .. }
            | Phrase::TutorialCount { .. }
            | Phrase::TutorialDone { .. }
            | Phrase::TutorialNoRoom { .. } => SpeechClass::Correction,
            Phrase::TurnTo { .. }
            | Phrase::TurnAndWalk { .. }
            | Phrase::WalkAhead { .. }
            | Phrase::StepsLeft { .. }
            | Phrase::ThenTurn { .. }
            | Phrase::Unreachable { .. }
            | Phrase::NoRouteYet
            | Phrase::LookingFor { .. }
            | Phrase::Ready
            | Phrase::Resumed
            | Phrase::TrackingRestored
            | Phrase::CameraResumed
            | Phrase::DepthResumed
            | Phrase::StillLooking
            | Phrase::Explore { .. }
            | Phrase::Detour { .. }
            | Phrase::ScanAgain
            | Phrase::Checking { .. }
            | Phrase::CheckingUnavailable
            | Phrase::ReachTurn { .. }
            | Phrase::ReachContext { .. }
            | Phrase::ReachFeel { .. }
            | Phrase::TouchRoute { .. }
            | Phrase::HandCue(_)
            | Phrase::ShowHand
            | Phrase::HandOutOfView
            | Phrase::FeelAround
            | Phrase::TutorialIntro { .. } => SpeechClass::Progress,
            Phrase::DistanceMetres { .. }
            | Phrase::NothingToRepeat
            | Phrase::NothingFoundYet
            | Phrase::NotUnderstood { .. }
            | Phrase::NotIt { .. }
            | Phrase::Surroundings { .. }
            | Phrase::NothingAround
            | Phrase::Tactile { .. } => {
                SpeechClass::Description
            }
        }
    }
}

/// One thing a stage would like said. The phrase is also the content key for deduplication:
/// two items say the same thing exactly when their phrases are equal (so `StepsLeft` dedupes
/// on the same count, `ObstacleAhead` on the same label and side).
#[derive(Debug, Clone, PartialEq)]
pub struct SpeechItem {
    pub class: SpeechClass,
    pub phrase: Phrase,
}

impl SpeechItem {
    pub fn new(class: SpeechClass, phrase: Phrase) -> SpeechItem {
        SpeechItem { class, phrase }
    }

    /// An item in the phrase's usual class ([`SpeechClass::for_phrase`]).
    pub fn from_phrase(phrase: Phrase) -> SpeechItem {
        SpeechItem { class: SpeechClass::for_phrase(&phrase), phrase }
    }
}

/// The clock direction a phrase tells the user to face, if it gives one.
pub(crate) fn spoken_direction(phrase: &Phrase) -> Option<u8> {
    match phrase {
        Phrase::WalkAhead { .. } => Some(12),
        Phrase::TurnTo { clock }
        | Phrase::TurnAndWalk { clock, .. }
        | Phrase::WrongWay { clock }
        | Phrase::PassedTurn { clock }
        | Phrase::OffRoute { clock, .. } => Some(*clock),
        _ => None,
    }
}

/// The direction of a phrase that hysteresis may hold back. Corrections (wrong way, passed the
/// turn, off route) are excluded: a deviation must be answered within 100 ms (paper 4.3.3).
pub(super) fn held_direction(phrase: &Phrase) -> Option<u8> {
    match phrase {
        Phrase::WalkAhead { .. } | Phrase::TurnTo { .. } | Phrase::TurnAndWalk { .. } => spoken_direction(phrase),
        _ => None,
    }
}
