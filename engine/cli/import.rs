//! `touvigation import stray DIR --out session.mcap` and `touvigation import record3d DIR --out
//! session.mcap`: convert a phone capture into a recorded session (formats: docs/importers.md).

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use touvigation::import::{self, ImportError, ImportReport, Sink};
use touvigation::input::Input;
use touvigation::session::{SessionMeta, SessionWriter};

/// Most frame numbers listed per kind of skip; the rest are counted.
const MAX_LISTED_FRAMES: usize = 12;

#[derive(Debug, Clone, clap::Subcommand)]
pub enum ImportCommand {
    /// Import a Stray Scanner export (depth/, confidence/, odometry.csv, camera_matrix.csv).
    Stray {
        /// The export directory.
        dir: PathBuf,
        /// The session file to write (MCAP).
        #[arg(long)]
        out: PathBuf,
    },
    /// Import a Record3D "EXR + JPG" export (metadata.json, depth/<i>.exr).
    Record3d {
        /// The export directory.
        dir: PathBuf,
        /// The session file to write (MCAP).
        #[arg(long)]
        out: PathBuf,
    },
}

type ImportFn = fn(&Path, &mut Sink<'_>) -> Result<ImportReport, ImportError>;

/// Import, write the session, print a one-line summary and what was skipped.
pub fn run(cmd: &ImportCommand) -> Result<(), String> {
    let (format, dir, out, import_each): (&str, &Path, &Path, ImportFn) = match cmd {
        ImportCommand::Stray { dir, out } => (import::stray::FORMAT, dir, out, import::stray::import_each),
        ImportCommand::Record3d { dir, out } => (import::record3d::FORMAT, dir, out, import::record3d::import_each),
    };
    // Write beside the target and rename at the end: a failed import leaves no half-written
    // session behind and never clobbers an existing file at `out`.
    let partial = partial_path(out);
    let file = File::create(&partial).map_err(|e| format!("cannot create {}: {e}", partial.display()))?;
    let result = write_session(format, dir, file, import_each).and_then(|report| {
        std::fs::rename(&partial, out).map_err(|e| format!("cannot move {} to {}: {e}", partial.display(), out.display()))?;
        Ok(report)
    });
    match result {
        Ok(report) => {
            println!("{} -> {}", report.summary(), out.display());
            for line in report_lines(&report) {
                println!("  {line}");
            }
            Ok(())
        }
        Err(e) => {
            let _ = std::fs::remove_file(&partial);
            Err(format!("import {format} {}: {e}", dir.display()))
        }
    }
}

/// `session.mcap` -> `session.mcap.part`, in the same directory so the rename stays on one
/// file system.
fn partial_path(out: &Path) -> PathBuf {
    let mut name = out.file_name().map(|n| n.to_os_string()).unwrap_or_else(|| "session.mcap".into());
    name.push(".part");
    out.with_file_name(name)
}

fn write_session(format: &str, dir: &Path, file: File, import_each: ImportFn) -> Result<ImportReport, String> {
    let meta = SessionMeta {
        source: format.to_string(),
        description: format!("imported from the {format} export {}", dir.display()),
        ..SessionMeta::default()
    };
    let mut writer = SessionWriter::new(BufWriter::new(file), &meta).map_err(|e| e.to_string())?;
    let mut sink = |t_s: f64, input: Input| writer.write(t_s, &input).map_err(|e| e.to_string());
    let report = import_each(dir, &mut sink).map_err(|e| e.to_string())?;
    let buffered = writer.finish().map_err(|e| e.to_string())?;
    buffered.into_inner().map_err(|e| format!("writing the session failed: {}", e.error()))?;
    Ok(report)
}

/// Skips grouped by kind (with frame numbers and the first reason), then the notes.
fn report_lines(report: &ImportReport) -> Vec<String> {
    let mut lines = Vec::new();
    for (code, count) in report.skip_counts() {
        let of_kind: Vec<_> = report.skipped.iter().filter(|s| s.reason.code() == code).collect();
        let mut frames: Vec<String> =
            of_kind.iter().take(MAX_LISTED_FRAMES).map(|s| s.frame.map_or("?".to_string(), |f| f.to_string())).collect();
        if count > MAX_LISTED_FRAMES {
            frames.push(format!("... {} more", count - MAX_LISTED_FRAMES));
        }
        let first = of_kind.first().map(|s| s.reason.to_string()).unwrap_or_default();
        lines.push(format!("skipped {count} ({code}): frames {}; first: {first}", frames.join(", ")));
    }
    for note in &report.notes {
        lines.push(format!("note: {note}"));
    }
    lines
}
