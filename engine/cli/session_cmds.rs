//! `replay` and `info`.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::PathBuf;

use touvigation::session::{read_session, Session};
use touvigation::{replay, Language};

#[derive(clap::Args)]
pub struct ReplayArgs {
    /// Session file (.mcap)
    pub session: PathBuf,
    /// Override the recorded language (en or zh)
    #[arg(long)]
    pub language: Option<String>,
}

#[derive(clap::Args)]
pub struct InfoArgs {
    pub session: PathBuf,
}

pub fn load(path: &PathBuf) -> Result<Session, String> {
    let bytes = std::fs::read(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let session = read_session(&bytes).map_err(|e| format!("{}: {e}", path.display()))?;
    if let Some(t) = &session.truncated {
        eprintln!(
            "warning: {} is truncated at byte {} of {} ({}); replaying the {} complete inputs before it",
            path.display(),
            t.offset,
            bytes.len(),
            t.reason,
            session.inputs.len()
        );
    }
    for s in &session.skipped {
        eprintln!("warning: skipped record at byte {}: {}", s.offset, s.reason);
    }
    Ok(session)
}

pub fn replay(args: &ReplayArgs) -> Result<(), String> {
    let session = load(&args.session)?;
    let mut config = session.meta.config.clone();
    if let Some(l) = &args.language {
        config.language = match l.as_str() {
            "en" => Language::English,
            "zh" => Language::Mandarin,
            other => return Err(format!("unknown language {other:?} (use en or zh)")),
        };
    }
    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    for line in replay::transcript(config, &session.inputs) {
        writeln!(out, "{line}").map_err(|e| e.to_string())?;
    }
    Ok(())
}

pub fn info(args: &InfoArgs) -> Result<(), String> {
    let session = load(&args.session)?;
    let mut kinds: BTreeMap<&str, usize> = BTreeMap::new();
    let mut depth_frames = 0;
    for (_, input) in &session.inputs {
        *kinds.entry(input.kind()).or_default() += 1;
        if let touvigation::Input::Frame(f) = input {
            depth_frames += f.depth_size.is_some() as usize;
        }
    }
    println!("source:      {}", session.meta.source);
    println!("description: {}", session.meta.description);
    println!("config:      {}", serde_json::to_string(&session.meta.config).unwrap_or_default());
    println!("duration:    {:.3} s", session.duration_s());
    println!("inputs:      {} ({} frames with depth)", session.inputs.len(), depth_frames);
    for (kind, n) in kinds {
        println!("  {kind:<13} {n}");
    }
    match &session.truncated {
        Some(t) => println!("truncated:   at byte {} ({})", t.offset, t.reason),
        None => println!("truncated:   no"),
    }
    Ok(())
}
