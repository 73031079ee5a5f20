//! Every knob of the simulator with its default (the defaults and their reasons are listed in
//! `docs/simulator.md`). `SimOptions::ideal` turns every fault and noise source off.

use serde::{Deserialize, Serialize};

use crate::config::{MAX_USER_HEIGHT_M, MIN_USER_HEIGHT_M};

/// Which world frame poses and ground truth are expressed in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WorldFrame {
    /// The room file's frame: floor at y = 0, origin at a room corner (like WebXR `local-floor`).
    #[default]
    Room,
    /// ARKit's: origin at the first camera position, gravity aligned, the first camera heading is -z
    /// (so the floor is at about -0.72 x height).
    ArkitSession,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
// Unknown fields are errors so a misspelt option in a --options file is not silently ignored.
#[serde(default, deny_unknown_fields)]
pub struct SimOptions {
    /// Seeds every random choice; same room + target + options => identical inputs.
    pub seed: u64,
    pub user_height_m: f32,
    /// Camera frame (pose) rate.
    pub fps: f64,
    /// Frames carrying depth per second (0 = none); depth goes on the first frame at or after each tick.
    pub depth_hz: f64,
    /// Detector runs per second.
    pub detector_hz: f64,
    /// Hand-pose detector runs per second (only while a hand is in view).
    pub hand_hz: f64,
    /// The simulation stops here even if the walk is not over.
    pub max_duration_s: f64,
    /// Session time of the spoken command; `None` sends none.
    pub command_at_s: Option<f64>,
    /// Command text; empty means "find the <target label>".
    pub command_text: String,
    /// Session time of the target lock: an `Input::Target` with the target object's true box in
    /// the session's world frame and its label, as a host with its own lock would send it.
    /// Default 1.5 s (0.5 s after the default command; move it with `command_at_s`); `None` sends none.
    pub target_lock_at_s: Option<f64>,
    /// Added to session time to make frame timestamps (a host clock that did not start at 0).
    pub frame_clock_offset_s: f64,
    pub world_frame: WorldFrame,
    pub camera: CameraOptions,
    pub walk: WalkOptions,
    pub depth: DepthOptions,
    pub tracking: TrackingOptions,
    pub detector: DetectorOptions,
    pub hand: HandOptions,
    pub pedometer: PedometerOptions,
}

impl Default for SimOptions {
    fn default() -> Self {
        SimOptions {
            seed: 0,
            user_height_m: 1.70,
            fps: 60.0,
            depth_hz: 10.0,
            detector_hz: 10.0,
            hand_hz: 10.0,
            max_duration_s: 240.0,
            command_at_s: Some(1.0),
            command_text: String::new(),
            target_lock_at_s: Some(1.5),
            frame_clock_offset_s: 100.0,
            world_frame: WorldFrame::Room,
            camera: CameraOptions::default(),
            walk: WalkOptions::default(),
            depth: DepthOptions::default(),
            tracking: TrackingOptions::default(),
            detector: DetectorOptions::default(),
            hand: HandOptions::default(),
            pedometer: PedometerOptions::default(),
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
// Unknown fields are errors so a misspelt option in a --options file is not silently ignored.
#[serde(default, deny_unknown_fields)]
pub struct CameraOptions {
    /// Intrinsics for the `image_width_px` x `image_height_px` colour image (ARKit's 1920x1440).
    pub fx: f32,
    pub fy: f32,
    pub cx: f32,
    pub cy: f32,
    pub image_width_px: u32,
    pub image_height_px: u32,
    pub depth_width_px: u32,
    pub depth_height_px: u32,
    /// Per-session random offsets of the focal length and principal point (device calibration spread).
    pub focal_jitter_px: f32,
    pub principal_jitter_px: f32,
    /// Chest camera height as a fraction of body height (Drillis & Contini: chest 0.720).
    pub chest_height_ratio: f32,
    /// Camera in front of the body axis (the phone sits on the chest surface).
    pub chest_forward_m: f32,
    /// Downward pitch of the chest mount; the session's value is drawn in `pitch_down_deg +- pitch_spread_deg`.
    pub pitch_down_deg: f32,
    pub pitch_spread_deg: f32,
    /// Roll of the phone about its optical axis: 0 landscape (image x right), 90 portrait.
    pub mount_roll_deg: f32,
    /// Walking sway: lateral (once per stride) and vertical bob (once per step), metres at full speed.
    pub sway_lateral_m: f32,
    pub bob_vertical_m: f32,
    /// Torso yaw and roll oscillation per stride, degrees.
    pub sway_yaw_deg: f32,
    pub sway_roll_deg: f32,
    /// Slow irregular wobble of the mount (sum of sines), degrees.
    pub wobble_deg: f32,
}

impl Default for CameraOptions {
    fn default() -> Self {
        CameraOptions {
            fx: 1450.0,
            fy: 1450.0,
            cx: 960.0,
            cy: 720.0,
            image_width_px: 1920,
            image_height_px: 1440,
            depth_width_px: 256,
            depth_height_px: 192,
            focal_jitter_px: 10.0,
            principal_jitter_px: 4.0,
            chest_height_ratio: 0.72,
            chest_forward_m: 0.12,
            pitch_down_deg: 17.5,
            pitch_spread_deg: 2.5,
            mount_roll_deg: 0.0,
            sway_lateral_m: 0.025,
            bob_vertical_m: 0.015,
            sway_yaw_deg: 3.0,
            sway_roll_deg: 1.5,
            wobble_deg: 0.8,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
// Unknown fields are errors so a misspelt option in a --options file is not silently ignored.
#[serde(default, deny_unknown_fields)]
pub struct WalkOptions {
    /// Cruise speed; the session's value is drawn in `speed_m_s * (1 +- speed_spread)`.
    pub speed_m_s: f32,
    pub speed_spread: f32,
    pub accel_m_s2: f32,
    /// Turning on the spot at corners.
    pub turn_rate_deg_s: f32,
    /// The scan at the start: turn this far (positive = left) at this rate.
    pub scan_turn_deg: f32,
    pub scan_rate_deg_s: f32,
    /// Standing still at the start while tracking initialises.
    pub initial_wait_s: f32,
    /// Pause after each turn before walking on.
    pub pause_after_turn_s: f32,
    /// Step length as a fraction of body height (0.265 x 1.70 m = 0.45 m, a slow cautious step).
    pub step_length_ratio: f32,
    /// A pedometer step is counted per this much turning on the spot.
    pub turn_step_deg: f32,
    /// Body radius the route keeps from furniture.
    pub body_radius_m: f32,
    pub grid_cell_m: f32,
    /// The standing point is this far (horizontally) from the target centre.
    pub reach_min_m: f32,
    pub reach_max_m: f32,
    pub reach_preferred_m: f32,
    /// Hold still with the hand on the target for this long before the walk ends.
    pub hold_s: f32,
    /// Before the reach, stand facing the target this long (a person waiting for the engine to
    /// confirm what is in front of them; the grounding evaluation waits out its whole cap).
    pub look_s: f32,
    /// A deliberate wrong turn at one corner of the route (none by default).
    pub wrong_turn: Option<WrongTurn>,
    /// A deliberate overshoot of one corner of the route (none by default).
    pub overshoot: Option<Overshoot>,
}

/// At corner `at_corner` (1-based: the route's first corner after the start is 1) the walker
/// turns to the correct new heading plus `turn_deg` (positive = further left, as yaw counts),
/// walks `walk_m`, stops, turns around, walks back to the corner and goes on along the route.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WrongTurn {
    pub at_corner: usize,
    pub turn_deg: f32,
    pub walk_m: f32,
}

/// At corner `at_corner` (1-based) the walker does not stop but walks `extra_m` on past it,
/// stops, turns around, walks back to the corner and goes on along the route.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Overshoot {
    pub at_corner: usize,
    pub extra_m: f32,
}

impl Default for WalkOptions {
    fn default() -> Self {
        WalkOptions {
            speed_m_s: 0.5,
            speed_spread: 0.08,
            accel_m_s2: 0.8,
            turn_rate_deg_s: 45.0,
            scan_turn_deg: 360.0,
            scan_rate_deg_s: 30.0,
            initial_wait_s: 1.5,
            pause_after_turn_s: 0.3,
            step_length_ratio: 0.265,
            turn_step_deg: 45.0,
            body_radius_m: 0.3,
            grid_cell_m: 0.1,
            reach_min_m: 0.4,
            reach_max_m: 0.62,
            reach_preferred_m: 0.52,
            hold_s: 1.0,
            look_s: 0.4,
            wrong_turn: None,
            overshoot: None,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
// Unknown fields are errors so a misspelt option in a --options file is not silently ignored.
#[serde(default, deny_unknown_fields)]
pub struct DepthOptions {
    /// Gaussian range noise sd = (sigma_base_m + sigma_per_m * d) * grazing and reflectivity factors.
    pub sigma_base_m: f32,
    pub sigma_per_m: f32,
    /// Noise grows by (1 + grazing_gain * (1 - cos incidence)).
    pub grazing_gain: f32,
    /// Noise grows by (1 + dark_gain * (1 - reflectivity)).
    pub dark_gain: f32,
    /// Beyond this range there is no return (depth 0, confidence 0).
    pub max_range_m: f32,
    /// Closer than this there is no return.
    pub min_range_m: f32,
    /// High confidence needs range <= high_range_m, cos incidence >= high_cos, reflectivity >= high_reflectivity.
    pub high_range_m: f32,
    pub high_cos: f32,
    pub high_reflectivity: f32,
    /// Medium confidence needs range <= medium_range_m, cos >= medium_cos, reflectivity >= medium_reflectivity.
    pub medium_range_m: f32,
    pub medium_cos: f32,
    pub medium_reflectivity: f32,
    /// Random missing pixels, and extra misses on dark surfaces beyond `dark_dropout_range_m`.
    pub dropout_rate: f32,
    pub dark_dropout_rate: f32,
    pub dark_dropout_range_m: f32,
    /// Depth edges whose jump exceeds this fraction of the range are edges...
    pub edge_jump_ratio: f32,
    /// ...and their pixels become mixed "flying" pixels (confidence 0) with this probability.
    pub flying_pixel_rate: f32,
}

impl Default for DepthOptions {
    fn default() -> Self {
        DepthOptions {
            sigma_base_m: 0.002,
            sigma_per_m: 0.005,
            grazing_gain: 1.0,
            dark_gain: 0.5,
            max_range_m: 6.5,
            min_range_m: 0.12,
            high_range_m: 3.0,
            high_cos: 0.4,
            high_reflectivity: 0.25,
            medium_range_m: 4.5,
            medium_cos: 0.18,
            medium_reflectivity: 0.1,
            dropout_rate: 0.002,
            dark_dropout_rate: 0.3,
            dark_dropout_range_m: 2.5,
            edge_jump_ratio: 0.08,
            flying_pixel_rate: 0.5,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
// Unknown fields are errors so a misspelt option in a --options file is not silently ignored.
#[serde(default, deny_unknown_fields)]
pub struct TrackingOptions {
    /// Tracking reports `limited` for this long at the start (initialising).
    pub init_limited_s: f64,
    /// Expected tracking losses per minute after initialisation (Poisson).
    pub loss_rate_per_min: f64,
    pub loss_min_s: f64,
    pub loss_max_s: f64,
    /// While lost, the reported pose wanders off at this speed (and yaw rate) until relocalisation.
    pub loss_drift_m_s: f32,
    pub loss_yaw_drift_deg_s: f32,
    /// VIO drift: a session-constant direction times this fraction of the distance walked...
    pub drift_per_m: f32,
    /// ...plus a random walk of this many metres per square-root metre walked.
    pub drift_walk_m_per_sqrt_m: f32,
    /// Frames silently dropped by the host (never the first).
    pub frame_drop_rate: f64,
}

impl Default for TrackingOptions {
    fn default() -> Self {
        TrackingOptions {
            init_limited_s: 0.5,
            loss_rate_per_min: 0.5,
            loss_min_s: 0.3,
            loss_max_s: 1.2,
            loss_drift_m_s: 0.08,
            loss_yaw_drift_deg_s: 3.0,
            drift_per_m: 0.01,
            drift_walk_m_per_sqrt_m: 0.003,
            frame_drop_rate: 0.003,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
// Unknown fields are errors so a misspelt option in a --options file is not silently ignored.
#[serde(default, deny_unknown_fields)]
pub struct DetectorOptions {
    /// Result delivered this long after the frame it ran on (the paper's detector: 30 ms).
    pub latency_s: f64,
    /// Chance a well visible object is missed anyway.
    pub miss_rate: f64,
    /// Fraction of sample points that must be visible before an object can be detected at all...
    pub min_visible_fraction: f32,
    /// ...and the fraction from which visibility no longer lowers the detection chance.
    pub full_visible_fraction: f32,
    /// Box side (fraction of the image width) below which nothing is detected, and from which size no longer matters.
    pub min_box_side: f32,
    pub full_box_side: f32,
    /// Camera angular speed (rad/s) at which motion blur halves the detection chance.
    pub blur_half_rad_s: f32,
    /// Box edge jitter sd as a fraction of the box size, plus an absolute floor (normalised units).
    pub jitter_frac: f32,
    pub jitter_abs: f32,
    /// Chance the label is swapped for a confusable class (cup -> bottle, vase ...).
    pub flicker_rate: f64,
    /// The paper saw labels "collapse when the user moves": the swap chance grows by this per
    /// rad/s of camera rotation (capped at 0.9).
    pub motion_flicker_per_rad_s: f64,
    /// The paper saw "the same still object get different labels": for each object and each 60
    /// degree viewing direction, this is the chance that direction has its own wrong label...
    pub view_confusion_rate: f64,
    /// ...which is then reported this often from that direction.
    pub view_confusion_strength: f64,
    /// Expected false positives per detector run.
    pub false_positive_rate: f64,
    /// Scores below this are not reported (the host's threshold).
    pub score_threshold: f32,
}

impl Default for DetectorOptions {
    fn default() -> Self {
        DetectorOptions {
            latency_s: 0.03,
            miss_rate: 0.08,
            min_visible_fraction: 0.15,
            full_visible_fraction: 0.5,
            min_box_side: 0.008,
            full_box_side: 0.04,
            blur_half_rad_s: 2.0,
            jitter_frac: 0.03,
            jitter_abs: 0.002,
            flicker_rate: 0.08,
            motion_flicker_per_rad_s: 0.3,
            view_confusion_rate: 0.25,
            view_confusion_strength: 0.5,
            false_positive_rate: 0.05,
            score_threshold: 0.25,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
// Unknown fields are errors so a misspelt option in a --options file is not silently ignored.
#[serde(default, deny_unknown_fields)]
pub struct HandOptions {
    /// Result delivered this long after its frame (the paper: 20 ms).
    pub latency_s: f64,
    pub miss_rate: f64,
    /// Joint position noise sd, normalised image units.
    pub jitter_norm: f32,
    /// At least this fraction of the 21 joints must fall inside the image.
    pub min_joints_in_view: f32,
}

impl Default for HandOptions {
    fn default() -> Self {
        HandOptions { latency_s: 0.02, miss_rate: 0.1, jitter_norm: 0.004, min_joints_in_view: 0.7 }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
// Unknown fields are errors so a misspelt option in a --options file is not silently ignored.
#[serde(default, deny_unknown_fields)]
pub struct PedometerOptions {
    /// Chance a walking step is not counted (phones undercount slow walking).
    pub walk_miss_rate: f64,
    /// Chance a shuffling step while turning on the spot is not counted.
    pub turn_miss_rate: f64,
}

impl Default for PedometerOptions {
    fn default() -> Self {
        PedometerOptions { walk_miss_rate: 0.03, turn_miss_rate: 0.5 }
    }
}

/// A wrong turn must leave the correct heading by at least this much (the ground truth calls a
/// heading more than 15 deg off the route a deviation).
pub const MIN_WRONG_TURN_DEG: f32 = 20.0;

/// A bad option value (which field, why).
#[derive(Debug, Clone, PartialEq)]
pub struct OptionProblem {
    pub field: &'static str,
    pub detail: String,
}

impl SimOptions {
    /// Defaults with this seed.
    pub fn with_seed(seed: u64) -> SimOptions {
        SimOptions { seed, ..SimOptions::default() }
    }

    /// No noise and no faults: exact depth (still whole millimetres), every visible object
    /// detected with an exact box, steady tracking, no sway. For tests and debugging.
    pub fn ideal(seed: u64) -> SimOptions {
        let mut o = SimOptions::with_seed(seed);
        o.camera.focal_jitter_px = 0.0;
        o.camera.principal_jitter_px = 0.0;
        o.camera.pitch_spread_deg = 0.0;
        o.camera.sway_lateral_m = 0.0;
        o.camera.bob_vertical_m = 0.0;
        o.camera.sway_yaw_deg = 0.0;
        o.camera.sway_roll_deg = 0.0;
        o.camera.wobble_deg = 0.0;
        o.walk.speed_spread = 0.0;
        o.depth = DepthOptions {
            sigma_base_m: 0.0,
            sigma_per_m: 0.0,
            dropout_rate: 0.0,
            dark_dropout_rate: 0.0,
            flying_pixel_rate: 0.0,
            ..DepthOptions::default()
        };
        o.tracking = TrackingOptions {
            init_limited_s: 0.0,
            loss_rate_per_min: 0.0,
            drift_per_m: 0.0,
            drift_walk_m_per_sqrt_m: 0.0,
            frame_drop_rate: 0.0,
            ..TrackingOptions::default()
        };
        o.detector = DetectorOptions {
            miss_rate: 0.0,
            jitter_frac: 0.0,
            jitter_abs: 0.0,
            flicker_rate: 0.0,
            motion_flicker_per_rad_s: 0.0,
            view_confusion_rate: 0.0,
            false_positive_rate: 0.0,
            blur_half_rad_s: 1e6,
            ..DetectorOptions::default()
        };
        o.hand = HandOptions { miss_rate: 0.0, jitter_norm: 0.0, ..HandOptions::default() };
        o.pedometer = PedometerOptions { walk_miss_rate: 0.0, turn_miss_rate: 0.0 };
        o
    }

    /// Check every field; the first problem found is returned.
    pub fn check(&self) -> Result<(), OptionProblem> {
        let c = &self.camera;
        let w = &self.walk;
        let d = &self.depth;
        let t = &self.tracking;
        let det = &self.detector;
        let h = &self.hand;
        let p = &self.pedometer;
        range64("fps", self.fps, 1.0, 240.0)?;
        range64("depth_hz", self.depth_hz, 0.0, self.fps)?;
        range64("detector_hz", self.detector_hz, 0.0, self.fps)?;
        range64("hand_hz", self.hand_hz, 0.0, self.fps)?;
        range64("max_duration_s", self.max_duration_s, 0.0, 3600.0)?;
        if let Some(at) = self.command_at_s {
            range64("command_at_s", at, 0.0, 3600.0)?;
        }
        if let Some(at) = self.target_lock_at_s {
            range64("target_lock_at_s", at, 0.0, 3600.0)?;
        }
        if self.command_text.len() > 1024 {
            return Err(problem("command_text", format!("{} bytes is too long", self.command_text.len())));
        }
        range64("frame_clock_offset_s", self.frame_clock_offset_s, 0.0, 1.0e9)?;
        range("user_height_m", self.user_height_m, MIN_USER_HEIGHT_M, MAX_USER_HEIGHT_M)?;
        range("camera.fx", c.fx, 100.0, 10_000.0)?;
        range("camera.fy", c.fy, 100.0, 10_000.0)?;
        for (f, v) in [("camera.image_width_px", c.image_width_px), ("camera.image_height_px", c.image_height_px)] {
            if !(16..=16_384).contains(&v) {
                return Err(problem(f, format!("{v} px")));
            }
        }
        for (f, v) in [("camera.depth_width_px", c.depth_width_px), ("camera.depth_height_px", c.depth_height_px)] {
            if !(4..=1024).contains(&v) {
                return Err(problem(f, format!("{v} px")));
            }
        }
        range("camera.principal_jitter_px", c.principal_jitter_px, 0.0, 50.0)?;
        range("camera.cx", c.cx, c.principal_jitter_px, c.image_width_px as f32 - c.principal_jitter_px)?;
        range("camera.cy", c.cy, c.principal_jitter_px, c.image_height_px as f32 - c.principal_jitter_px)?;
        range("camera.focal_jitter_px", c.focal_jitter_px, 0.0, 50.0)?;
        range("camera.chest_height_ratio", c.chest_height_ratio, 0.4, 0.95)?;
        range("camera.chest_forward_m", c.chest_forward_m, 0.0, 0.4)?;
        range("camera.pitch_down_deg", c.pitch_down_deg, -30.0, 80.0)?;
        range("camera.pitch_spread_deg", c.pitch_spread_deg, 0.0, 20.0)?;
        range("camera.mount_roll_deg", c.mount_roll_deg, -180.0, 180.0)?;
        range("camera.sway_lateral_m", c.sway_lateral_m, 0.0, 0.2)?;
        range("camera.bob_vertical_m", c.bob_vertical_m, 0.0, 0.2)?;
        range("camera.sway_yaw_deg", c.sway_yaw_deg, 0.0, 20.0)?;
        range("camera.sway_roll_deg", c.sway_roll_deg, 0.0, 20.0)?;
        range("camera.wobble_deg", c.wobble_deg, 0.0, 20.0)?;
        range("walk.speed_m_s", w.speed_m_s, 0.05, 3.0)?;
        range("walk.speed_spread", w.speed_spread, 0.0, 0.5)?;
        range("walk.accel_m_s2", w.accel_m_s2, 0.05, 10.0)?;
        range("walk.turn_rate_deg_s", w.turn_rate_deg_s, 1.0, 720.0)?;
        range("walk.scan_turn_deg", w.scan_turn_deg, -1080.0, 1080.0)?;
        range("walk.scan_rate_deg_s", w.scan_rate_deg_s, 1.0, 720.0)?;
        range("walk.initial_wait_s", w.initial_wait_s, 0.0, 60.0)?;
        range("walk.pause_after_turn_s", w.pause_after_turn_s, 0.0, 10.0)?;
        range("walk.step_length_ratio", w.step_length_ratio, 0.05, 0.6)?;
        range("walk.turn_step_deg", w.turn_step_deg, 5.0, 360.0)?;
        range("walk.body_radius_m", w.body_radius_m, 0.05, 1.0)?;
        range("walk.grid_cell_m", w.grid_cell_m, 0.02, 0.5)?;
        range("walk.reach_min_m", w.reach_min_m, 0.1, 2.0)?;
        range("walk.reach_max_m", w.reach_max_m, w.reach_min_m, 2.0)?;
        range("walk.reach_preferred_m", w.reach_preferred_m, w.reach_min_m, w.reach_max_m)?;
        range("walk.hold_s", w.hold_s, 0.0, 60.0)?;
        range("walk.look_s", w.look_s, 0.0, 3600.0)?;
        if let Some(d) = &w.wrong_turn {
            if d.at_corner == 0 {
                return Err(problem("walk.wrong_turn.at_corner", "corners are numbered from 1".into()));
            }
            range("walk.wrong_turn.turn_deg", d.turn_deg, -180.0, 180.0)?;
            if d.turn_deg.abs() < MIN_WRONG_TURN_DEG {
                return Err(problem(
                    "walk.wrong_turn.turn_deg",
                    format!("{} is within {MIN_WRONG_TURN_DEG} deg of the correct heading (not a wrong turn)", d.turn_deg),
                ));
            }
            range("walk.wrong_turn.walk_m", d.walk_m, 0.1, 20.0)?;
        }
        if let Some(d) = &w.overshoot {
            if d.at_corner == 0 {
                return Err(problem("walk.overshoot.at_corner", "corners are numbered from 1".into()));
            }
            range("walk.overshoot.extra_m", d.extra_m, 0.1, 20.0)?;
        }
        if let (Some(a), Some(b)) = (&w.wrong_turn, &w.overshoot) {
            if a.at_corner == b.at_corner {
                return Err(problem("walk.overshoot.at_corner", format!("corner {} already has the wrong turn", b.at_corner)));
            }
        }
        range("depth.sigma_base_m", d.sigma_base_m, 0.0, 1.0)?;
        range("depth.sigma_per_m", d.sigma_per_m, 0.0, 1.0)?;
        range("depth.grazing_gain", d.grazing_gain, 0.0, 100.0)?;
        range("depth.dark_gain", d.dark_gain, 0.0, 100.0)?;
        range("depth.max_range_m", d.max_range_m, 0.5, 60.0)?;
        range("depth.min_range_m", d.min_range_m, 0.0, d.max_range_m)?;
        range("depth.high_range_m", d.high_range_m, 0.0, 100.0)?;
        range("depth.medium_range_m", d.medium_range_m, 0.0, 100.0)?;
        for (f, v) in [
            ("depth.high_cos", d.high_cos),
            ("depth.medium_cos", d.medium_cos),
            ("depth.high_reflectivity", d.high_reflectivity),
            ("depth.medium_reflectivity", d.medium_reflectivity),
            ("depth.dropout_rate", d.dropout_rate),
            ("depth.dark_dropout_rate", d.dark_dropout_rate),
            ("depth.flying_pixel_rate", d.flying_pixel_rate),
            ("detector.min_visible_fraction", det.min_visible_fraction),
            ("hand.min_joints_in_view", h.min_joints_in_view),
        ] {
            range(f, v, 0.0, 1.0)?;
        }
        range("depth.dark_dropout_range_m", d.dark_dropout_range_m, 0.0, 100.0)?;
        range("depth.edge_jump_ratio", d.edge_jump_ratio, 0.0, 10.0)?;
        range64("tracking.init_limited_s", t.init_limited_s, 0.0, 60.0)?;
        range64("tracking.loss_rate_per_min", t.loss_rate_per_min, 0.0, 60.0)?;
        range64("tracking.loss_min_s", t.loss_min_s, 0.0, 60.0)?;
        range64("tracking.loss_max_s", t.loss_max_s, t.loss_min_s, 60.0)?;
        range("tracking.loss_drift_m_s", t.loss_drift_m_s, 0.0, 10.0)?;
        range("tracking.loss_yaw_drift_deg_s", t.loss_yaw_drift_deg_s, 0.0, 90.0)?;
        range("tracking.drift_per_m", t.drift_per_m, 0.0, 1.0)?;
        range("tracking.drift_walk_m_per_sqrt_m", t.drift_walk_m_per_sqrt_m, 0.0, 1.0)?;
        range64("tracking.frame_drop_rate", t.frame_drop_rate, 0.0, 0.5)?;
        range64("detector.latency_s", det.latency_s, 0.0, 5.0)?;
        range64("detector.miss_rate", det.miss_rate, 0.0, 1.0)?;
        range("detector.full_visible_fraction", det.full_visible_fraction, det.min_visible_fraction, 1.0)?;
        range("detector.min_box_side", det.min_box_side, 0.0, 1.0)?;
        range("detector.full_box_side", det.full_box_side, det.min_box_side, 1.0)?;
        range("detector.blur_half_rad_s", det.blur_half_rad_s, 0.01, 1.0e9)?;
        range("detector.jitter_frac", det.jitter_frac, 0.0, 1.0)?;
        range("detector.jitter_abs", det.jitter_abs, 0.0, 0.5)?;
        range64("detector.flicker_rate", det.flicker_rate, 0.0, 1.0)?;
        range64("detector.motion_flicker_per_rad_s", det.motion_flicker_per_rad_s, 0.0, 10.0)?;
        range64("detector.view_confusion_rate", det.view_confusion_rate, 0.0, 1.0)?;
        range64("detector.view_confusion_strength", det.view_confusion_strength, 0.0, 1.0)?;
        range64("detector.false_positive_rate", det.false_positive_rate, 0.0, 10.0)?;
        range("detector.score_threshold", det.score_threshold, 0.0, 1.0)?;
        range64("hand.latency_s", h.latency_s, 0.0, 5.0)?;
        range64("hand.miss_rate", h.miss_rate, 0.0, 1.0)?;
        range("hand.jitter_norm", h.jitter_norm, 0.0, 0.5)?;
        range64("pedometer.walk_miss_rate", p.walk_miss_rate, 0.0, 1.0)?;
        range64("pedometer.turn_miss_rate", p.turn_miss_rate, 0.0, 1.0)?;
        Ok(())
    }
}

fn problem(field: &'static str, detail: String) -> OptionProblem {
    OptionProblem { field, detail }
}

fn range(field: &'static str, v: f32, lo: f32, hi: f32) -> Result<(), OptionProblem> {
    // Checked in f32 so the message shows the values as written (0.05, not 0.0500000007).
    if !v.is_finite() {
        return Err(problem(field, format!("{v} is not finite")));
    }
    if v < lo || v > hi {
        return Err(problem(field, format!("{v} is not in [{lo}, {hi}]")));
    }
    Ok(())
}

fn range64(field: &'static str, v: f64, lo: f64, hi: f64) -> Result<(), OptionProblem> {
    if !v.is_finite() {
        return Err(problem(field, format!("{v} is not finite")));
    }
    if v < lo || v > hi {
        return Err(problem(field, format!("{v} is not in [{lo}, {hi}]")));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_and_ideal_pass_and_bad_values_fail() {
        assert_eq!(SimOptions::default().check(), Ok(()));
        assert_eq!(SimOptions::ideal(3).check(), Ok(()));
        let o = SimOptions { depth_hz: f64::NAN, ..SimOptions::default() };
        assert_eq!(o.check().map_err(|p| p.field), Err("depth_hz"));
        let mut o = SimOptions::default();
        o.walk.reach_max_m = 0.1;
        assert_eq!(o.check().map_err(|p| p.field), Err("walk.reach_max_m"));
        let json = serde_json::to_string(&SimOptions::default()).unwrap();
        let back: SimOptions = serde_json::from_str(&json).unwrap();
        assert_eq!(back, SimOptions::default());
        let partial: SimOptions = serde_json::from_str(r#"{"seed": 5, "walk": {"speed_m_s": 0.7}}"#).unwrap();
        assert_eq!(partial.seed, 5);
        assert_eq!(partial.walk.speed_m_s, 0.7);
        assert_eq!(partial.walk.turn_rate_deg_s, WalkOptions::default().turn_rate_deg_s);
        assert!(serde_json::from_str::<SimOptions>(r#"{"sed": 5}"#).is_err(), "a misspelt field is an error");
        assert!(serde_json::from_str::<SimOptions>(r#"{"walk": {"sped_m_s": 1}}"#).is_err());
    }
}
