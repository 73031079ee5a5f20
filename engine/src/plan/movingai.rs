//! The Moving AI grid benchmark format (`.map` and `.scen`), to check the planner against
//! published optimal path lengths. Passable cells are `.`, `G` and `S`.

use super::grid::{Cell, Grid};

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MovingAiError {
    #[error("map line {line}: {detail}")]
    Map { line: usize, detail: String },
    #[error("scenario line {line}: {detail}")]
    Scenario { line: usize, detail: String },
}

#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    pub bucket: u32,
    pub map: String,
    pub start: Cell,
    pub goal: Cell,
    pub optimal_length: f64,
}

/// Largest map side accepted.
const MAX_SIDE: u32 = 8192;

pub fn parse_map(text: &str) -> Result<Grid, MovingAiError> {
    let err = |line: usize, detail: &str| MovingAiError::Map { line, detail: detail.to_string() };
    let mut lines = text.lines().enumerate();
    let (mut width, mut height) = (None, None);
    for (i, line) in lines.by_ref() {
        let mut parts = line.split_whitespace();
        match (parts.next(), parts.next()) {
            (Some("type"), _) => {}
            (Some("height"), Some(v)) => height = Some(v.parse::<u32>().map_err(|_| err(i + 1, "bad height"))?),
            (Some("width"), Some(v)) => width = Some(v.parse::<u32>().map_err(|_| err(i + 1, "bad width"))?),
            (Some("map"), None) => break,
            _ => return Err(err(i + 1, "unexpected header line")),
        }
    }
    let (Some(w), Some(h)) = (width, height) else {
        return Err(err(0, "missing width or height"));
    };
    if w == 0 || h == 0 || w > MAX_SIDE || h > MAX_SIDE {
        return Err(err(0, "map size out of range"));
    }
    let mut passable = Vec::with_capacity(w as usize * h as usize);
    let mut rows = 0;
    for (i, line) in lines {
        let row = line.trim_end_matches('\r');
        if row.is_empty() && rows == h {
            continue;
        }
        if rows == h {
            return Err(err(i + 1, "more rows than the height"));
        }
        if row.len() != w as usize {
            return Err(err(i + 1, &format!("row has {} cells, expected {w}", row.len())));
        }
        passable.extend(row.bytes().map(|b| matches!(b, b'.' | b'G' | b'S')));
        rows += 1;
    }
    if rows != h {
        return Err(err(0, &format!("{rows} rows, expected {h}")));
    }
    Grid::from_passable(w, h, passable).ok_or_else(|| err(0, "size mismatch"))
}

pub fn parse_scenarios(text: &str) -> Result<Vec<Scenario>, MovingAiError> {
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with("version") {
            continue;
        }
        let err = |detail: &str| MovingAiError::Scenario { line: i + 1, detail: detail.to_string() };
        let f: Vec<&str> = line.split_whitespace().collect();
        if f.len() != 9 {
            return Err(err(&format!("{} fields, expected 9", f.len())));
        }
        let num = |k: usize| f[k].parse::<u32>().map_err(|_| err(&format!("field {} is not a number", k + 1)));
        let optimal_length: f64 = f[8].parse().map_err(|_| err("bad optimal length"))?;
        if !optimal_length.is_finite() || optimal_length < 0.0 {
            return Err(err("bad optimal length"));
        }
        out.push(Scenario {
            bucket: num(0)?,
            map: f[1].to_string(),
            start: Cell::new(num(4)?, num(5)?),
            goal: Cell::new(num(6)?, num(7)?),
            optimal_length,
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_a_small_map_and_scenario() {
        let g = parse_map("type octile\nheight 2\nwidth 3\nmap\n.@G\nS.T\n").unwrap();
        assert!(g.is_passable(Cell::new(0, 0)) && !g.is_passable(Cell::new(1, 0)) && g.is_passable(Cell::new(2, 0)));
        assert!(g.is_passable(Cell::new(0, 1)) && !g.is_passable(Cell::new(2, 1)));
        let s = parse_scenarios("version 1\n0\tm.map\t3\t2\t0\t0\t2\t0\t2.00000000\n").unwrap();
        assert_eq!(s[0].start, Cell::new(0, 0));
        assert_eq!(s[0].optimal_length, 2.0);
    }

    #[test]
    fn malformed_files_are_errors() {
        assert!(parse_map("").is_err());
        assert!(parse_map("type octile\nheight 2\nwidth 3\nmap\n...\n").is_err());
        assert!(parse_map("type octile\nheight 1\nwidth 3\nmap\n....\n").is_err());
        assert!(parse_map("type octile\nheight 99999999999\nwidth 3\nmap\n").is_err());
        assert!(parse_scenarios("0 m 1 1 0 0 0").is_err());
        assert!(parse_scenarios("0 m 1 1 0 0 0 0 nan").is_err());
    }
}
