//! The hand envelope (paper 4.4, D3): from about 0.75 m to touching the object. Guidance
//! changes reference frame from the body to the arm and hand.
//!
//! - [`hand`]: joints to a 3D hand (lifting with depth, plausibility, smoothing);
//! - [`guide`]: the offset from the hand to the target in palms and forearms, left/right with
//!   hysteresis, height zones and posture;
//! - [`tactile`]: the touch route and the tactile description (LLM or built-in);
//! - [`stage`]: entering and leaving the stage, re-orientation, the search, "reached".

pub mod guide;
pub mod hand;
pub mod stage;
pub mod tactile;

pub use stage::{ReachEvent, ReachSnapshot, ReachStage};
