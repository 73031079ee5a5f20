//! Guidance on foot: personalised steps, clock directions, the walking state machine that turns
//! the route and the pose into things to say, and the stage that runs them in the engine.

pub mod clock;
pub mod explore;
pub mod leg;
pub mod stage;
pub mod steps;
pub mod tour;
pub mod tutorial;
pub mod walk;

pub use clock::{clock_hour, facing, signed_angle_deg};
pub use stage::{WalkSnapshot, WalkStage};
pub use steps::StepLength;
pub use walk::{Requests, Say, View, WalkGuide};
