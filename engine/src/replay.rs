//! Replay: feed a recorded input log through a fresh engine exactly as a live host would,
//! firing timers between inputs, and collect what it emitted. Natively and in wasm alike.

use crate::input::Input;
use crate::{Config, Emitted, Engine};

/// Drives an engine through an input log in time order (the harness of DESIGN.md section 7:
/// jump virtual time to the next input or timeout, whichever comes first).
pub struct Replayer<L: AsRef<[(f64, Input)]>> {
    engine: Engine,
    inputs: L,
    next: usize,
}

impl<L: AsRef<[(f64, Input)]>> Replayer<L> {
    pub fn new(config: Config, inputs: L) -> Replayer<L> {
        Replayer { engine: Engine::new(config), inputs, next: 0 }
    }

    pub fn engine(&self) -> &Engine {
        &self.engine
    }

    pub fn engine_mut(&mut self) -> &mut Engine {
        &mut self.engine
    }

    /// Index of the next input to be fed.
    pub fn position(&self) -> usize {
        self.next
    }

    pub fn is_done(&self) -> bool {
        self.next >= self.inputs.as_ref().len()
    }

    /// Feed every input with time `<= t_s`, firing due timers before each. Returns how many
    /// inputs were fed. Rejected inputs are part of the log too: the engine warns and goes on.
    pub fn advance_to(&mut self, t_s: f64) -> usize {
        let start = self.next;
        while let Some((t_input, input)) = self.inputs.as_ref().get(self.next) {
            let t_input = *t_input;
            if t_input > t_s {
                break;
            }
            let input = input.clone();
            self.fire_timers_before(t_input);
            // The engine reports and counts rejected inputs itself; replay goes on.
            let _ = self.engine.handle_input(t_input, input);
            self.next += 1;
        }
        self.fire_timers_before(t_s.min(self.last_input_time()));
        self.next - start
    }

    /// Start again from the first input with a fresh engine (seeking backwards).
    pub fn reset(&mut self) {
        self.engine = Engine::new(self.engine.config().clone());
        self.next = 0;
    }

    pub fn inputs(&self) -> &[(f64, Input)] {
        self.inputs.as_ref()
    }

    /// Feed everything.
    pub fn run_to_end(&mut self) {
        self.advance_to(f64::INFINITY);
    }

    pub fn drain(&mut self) -> Vec<Emitted> {
        std::iter::from_fn(|| self.engine.poll_output()).collect()
    }

    fn last_input_time(&self) -> f64 {
        self.inputs.as_ref().last().map(|(t, _)| *t).unwrap_or(0.0)
    }

    fn fire_timers_before(&mut self, t_s: f64) {
        // Each firing clears or moves its deadline; the bound guards against a timer that does not.
        for _ in 0..64 {
            match self.engine.next_timeout() {
                Some(deadline) if deadline <= t_s => self.engine.handle_timeout(deadline),
                _ => break,
            }
        }
    }
}

/// Replay a whole input log and return its transcript, one line per output.
pub fn transcript(config: Config, inputs: &[(f64, Input)]) -> Vec<String> {
    let mut r = Replayer::new(config, inputs);
    let mut lines = Vec::new();
    while let Some((t_next, _)) = inputs.get(r.position()) {
        let t_next = *t_next;
        r.advance_to(t_next);
        lines.extend(r.drain().iter().map(crate::transcript::line));
    }
    lines
}
