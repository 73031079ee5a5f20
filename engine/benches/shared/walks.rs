//! Simulated walks chained into one session for one long-lived engine.
//!
//! The scripted walker of `touvigation::sim` stops once it touches the cup (about a minute), so
//! a long session is made of walks to each of the 6 targets of L1 and L2 in turn (L1-1, L2-1,
//! L1-2, L2-2, ..., then again with the next seed). Each walk is streamed (never held in memory)
//! and shifted onto one clock and one world:
//!
//! - session times continue monotonically (`t + offset`), with `WALK_GAP_S` between walks; frame
//!   timestamps move with them through `SimOptions::frame_clock_offset_s`, so the frame times
//!   that detections and hand poses refer to move too;
//! - L2 lies `L2_OFFSET_X_M` east of L1 in the same world frame (frame positions and the target
//!   box shifted), so the two rooms' maps do not overlap: a home with two rooms;
//! - pedometer counts continue from the previous walk's last count;
//! - every walk after the first begins with the user saying "stop"; the walk's own command
//!   ("find the thermos cup", 1 s in) and target lock (1.5 s in) follow.
//!
//! Deterministic: the same `first_seed` and length give the same inputs.

use std::collections::VecDeque;

use touvigation::input::{CommandSource, Input, UserCommand};
use touvigation::sim::{self, Room, SimOptions, Simulator};

pub const L1_JSON: &str = include_str!("../../../fixtures/rooms/L1.json");
pub const L2_JSON: &str = include_str!("../../../fixtures/rooms/L2.json");

/// L2's world position east of L1's (L1 is 11.9 m wide: a metre between the rooms).
pub const L2_OFFSET_X_M: f32 = 13.0;
/// Session time between the end of one walk and the start of the next (under the engine's
/// 1 s camera-stall timeout: the camera keeps running while the user turns around).
pub const WALK_GAP_S: f64 = 0.5;
/// A walk that has not ended by then is cut off (the scripted walks take 40-90 s).
pub const MAX_WALK_S: f64 = 180.0;
pub const TARGETS_PER_ROOM: usize = 6;

/// Both study rooms, L1 then L2.
pub fn rooms() -> [Room; 2] {
    [Room::from_json(L1_JSON).expect("L1.json parses"), Room::from_json(L2_JSON).expect("L2.json parses")]
}

/// The simulator's defaults: 60 Hz frames, depth 10 Hz (256 x 192), detector 10 Hz, hand
/// poses 10 Hz while a hand is in view, all sensor faults and noise at their defaults.
pub fn walk_options(seed: u64, offset_s: f64) -> SimOptions {
    let defaults = SimOptions::with_seed(seed);
    SimOptions {
        max_duration_s: MAX_WALK_S,
        frame_clock_offset_s: defaults.frame_clock_offset_s + offset_s,
        ..defaults
    }
}

/// Which walk comes `index`-th: (room index, 1-based target, seed).
pub fn walk_plan(index: usize, first_seed: u64) -> (usize, usize, u64) {
    let room = index % 2;
    let target = (index / 2) % TARGETS_PER_ROOM + 1;
    let seed = first_seed + (index / (2 * TARGETS_PER_ROOM)) as u64;
    (room, target, seed)
}

/// A walk being streamed and how its inputs are shifted.
struct Current<'r> {
    sim: Simulator<'r>,
    offset_s: f64,
    offset_x_m: f32,
    last_t_s: f64,
}

/// The chained session as an iterator of `(session time, input)`, ending at the first input at
/// or after `end_s` (or after `max_walks` walks).
pub struct Walks<'r> {
    rooms: &'r [Room; 2],
    first_seed: u64,
    end_s: f64,
    max_walks: usize,
    next_walk: usize,
    next_offset_s: f64,
    steps_base: u64,
    last_steps: u64,
    current: Option<Current<'r>>,
    queued: VecDeque<(f64, Input)>,
    /// (room name, target, seed, start time) of each walk begun.
    pub log: Vec<(String, usize, u64, f64)>,
}

impl<'r> Walks<'r> {
    pub fn new(rooms: &'r [Room; 2], first_seed: u64, end_s: f64, max_walks: usize) -> Walks<'r> {
        Walks {
            rooms,
            first_seed,
            end_s,
            max_walks,
            next_walk: 0,
            next_offset_s: 0.0,
            steps_base: 0,
            last_steps: 0,
            current: None,
            queued: VecDeque::new(),
            log: Vec::new(),
        }
    }

    pub fn walks_begun(&self) -> usize {
        self.next_walk
    }

    fn start_next(&mut self) -> bool {
        if self.next_walk >= self.max_walks || self.next_offset_s >= self.end_s {
            return false;
        }
        let (room, target, seed) = walk_plan(self.next_walk, self.first_seed);
        let offset_s = self.next_offset_s;
        let opts = walk_options(seed, offset_s);
        let (sim, _) = sim::simulator(&self.rooms[room], target, &opts).expect("the scripted walk plans");
        if self.next_walk > 0 {
            let stop = UserCommand { text: "stop".to_string(), source: CommandSource::Voice };
            self.queued.push_back((offset_s, Input::UserCommand(stop)));
        }
        self.log.push((self.rooms[room].name.clone(), target, seed, offset_s));
        let offset_x_m = if room == 1 { L2_OFFSET_X_M } else { 0.0 };
        self.current = Some(Current { sim, offset_s, offset_x_m, last_t_s: 0.0 });
        self.steps_base = self.last_steps;
        self.next_walk += 1;
        true
    }

    /// The next input of the current walk, shifted; `None` when the walk is over.
    fn next_shifted(&mut self) -> Option<(f64, Input)> {
        let current = self.current.as_mut()?;
        let Some((t, mut input)) = current.sim.next() else {
            self.next_offset_s = current.offset_s + current.last_t_s + WALK_GAP_S;
            self.current = None;
            return None;
        };
        current.last_t_s = t;
        // The truth the simulator keeps per frame is not needed here.
        drop(current.sim.take_truth());
        let dx = current.offset_x_m;
        match &mut input {
            Input::Frame(f) => f.world_from_camera.position_m[0] += dx,
            Input::Target(b) => {
                b.min_m[0] += dx;
                b.max_m[0] += dx;
            }
            Input::Steps(s) => {
                s.cumulative += self.steps_base;
                self.last_steps = s.cumulative;
            }
            _ => {}
        }
        Some((current.offset_s + t, input))
    }
}

impl Iterator for Walks<'_> {
    type Item = (f64, Input);

    fn next(&mut self) -> Option<(f64, Input)> {
        loop {
            if let Some(queued) = self.queued.pop_front() {
                return Some(queued);
            }
            if self.current.is_none() && !self.start_next() {
                return None;
            }
            if let Some((t, input)) = self.next_shifted() {
                if t >= self.end_s {
                    self.current = None;
                    self.max_walks = 0;
                    return None;
                }
                return Some((t, input));
            }
        }
    }
}
