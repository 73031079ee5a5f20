//! `touvigation map SESSION --png out.png`: replay a session and render the final traversability
//! grid top-down, with the camera trail, so a recording (simulated or imported) can be checked by eye.

use std::path::PathBuf;

use touvigation::map::{CELL_DROP_OFF, CELL_FREE, CELL_OBSTACLE, CELL_TOO_CLOSE};
use touvigation::replay::Replayer;

use crate::session_cmds::load;

#[derive(clap::Args)]
pub struct MapArgs {
    /// Session file (.mcap)
    pub session: PathBuf,
    /// Where to write the picture
    #[arg(long)]
    pub png: PathBuf,
    /// Pixels per grid cell (a cell is 5 cm)
    #[arg(long, default_value_t = 4, value_parser = clap::value_parser!(u32).range(1..=16))]
    pub scale: u32,
}

const RGB_UNKNOWN: [u8; 3] = [128, 128, 128];
const RGB_FREE: [u8; 3] = [245, 245, 240];
const RGB_TOO_CLOSE: [u8; 3] = [250, 214, 165];
const RGB_OBSTACLE: [u8; 3] = [30, 30, 30];
const RGB_DROP_OFF: [u8; 3] = [200, 30, 30];
const RGB_TRAIL: [u8; 3] = [20, 90, 220];

pub fn run(args: &MapArgs) -> Result<(), String> {
    let session = load(&args.session)?;
    let mut replayer = Replayer::new(session.meta.config.clone(), &session.inputs[..]);
    replayer.run_to_end();
    let engine = replayer.engine();
    let mut summary = engine.mapper().summary();
    let mut codes = engine.mapper().cell_codes(engine.config().user_height_m);
    let mut note = String::new();
    if summary.grid_width == 0 || summary.grid_height == 0 {
        // No floor (a handful of frames, or a camera that never saw the floor): draw what the
        // voxels hold, seen from above, so the recording can still be checked.
        match occupied_columns(engine.mapper().voxels()) {
            Some((origin, w, h, cells)) => {
                summary.grid_origin_m = origin;
                summary.grid_width = w;
                summary.grid_height = h;
                codes = cells;
                note = "no floor found: occupied voxels seen from above; ".to_string();
            }
            None => {
                return Err(format!(
                    "{}: nothing to draw: {} depth frames fused, no depth return kept (frames need depth and normal tracking)",
                    args.session.display(),
                    summary.frames_fused
                ))
            }
        }
    }
    let (w, h) = (summary.grid_width, summary.grid_height);
    let s = args.scale;
    let (pw, ph) = (w * s, h * s);
    let mut rgb = vec![0u8; (pw * ph * 3) as usize];
    // Seen from above as in the app: +x to the right, -z (forward of the start pose) up, so
    // image rows follow grid rows (+z down).
    for j in 0..h {
        for i in 0..w {
            let code = codes.get((j * w + i) as usize).copied().unwrap_or(0);
            let colour = match code {
                CELL_FREE => RGB_FREE,
                CELL_TOO_CLOSE => RGB_TOO_CLOSE,
                CELL_OBSTACLE => RGB_OBSTACLE,
                CELL_DROP_OFF => RGB_DROP_OFF,
                _ => RGB_UNKNOWN,
            };
            for dy in 0..s {
                for dx in 0..s {
                    put(&mut rgb, pw, ph, i * s + dx, j * s + dy, colour);
                }
            }
        }
    }
    let [ox, oz] = summary.grid_origin_m;
    let to_px = |x_m: f32, z_m: f32| {
        let u = (x_m - ox) / summary.grid_cell_m * s as f32;
        let v = (z_m - oz) / summary.grid_cell_m * s as f32;
        (u, v)
    };
    let trail = engine.snapshot().trail_world_m;
    for pair in trail.windows(2) {
        let (a, b) = (to_px(pair[0][0], pair[0][2]), to_px(pair[1][0], pair[1][2]));
        let steps = ((b.0 - a.0).abs().max((b.1 - a.1).abs()).ceil() as u32).max(1);
        for k in 0..=steps {
            let t = k as f32 / steps as f32;
            let (u, v) = (a.0 + (b.0 - a.0) * t, a.1 + (b.1 - a.1) * t);
            for (du, dv) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                if u >= 0.0 && v >= 0.0 {
                    put(&mut rgb, pw, ph, u as u32 + du, v as u32 + dv, RGB_TRAIL);
                }
            }
        }
    }
    let floor = summary.floor_y_m.map_or("unknown".to_string(), |y| format!("{y:.3} m"));
    let legend = format!(
        "{note}grid {w}x{h} cells of {:.0} cm, origin x {ox:.2} m z {oz:.2} m; floor height {floor}; free {}, obstacle {}, drop-off {}, unknown {}; {} depth frames fused; trail blue",
        summary.grid_cell_m * 100.0,
        summary.free_cells,
        summary.obstacle_cells,
        summary.drop_off_cells,
        summary.unknown_cells,
        summary.frames_fused
    );
    write_png(&args.png, pw, ph, &rgb, &legend)?;
    println!("{}: {legend}", args.png.display());
    Ok(())
}

fn put(rgb: &mut [u8], w: u32, h: u32, x: u32, y: u32, c: [u8; 3]) {
    if x < w && y < h {
        let k = ((y * w + x) * 3) as usize;
        if let Some(px) = rgb.get_mut(k..k + 3) {
            px.copy_from_slice(&c);
        }
    }
}

fn write_png(path: &PathBuf, w: u32, h: u32, rgb: &[u8], legend: &str) -> Result<(), String> {
    let fail = |e: &dyn std::fmt::Display| format!("cannot write {}: {e}", path.display());
    let file = std::fs::File::create(path).map_err(|e| fail(&e))?;
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), w, h);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    enc.add_text_chunk("Description".to_string(), legend.to_string()).map_err(|e| fail(&e))?;
    let mut writer = enc.write_header().map_err(|e| fail(&e))?;
    writer.write_image_data(rgb).map_err(|e| fail(&e))?;
    writer.finish().map_err(|e| fail(&e))
}

/// Voxel columns holding an occupied voxel, as obstacle codes on a grid (origin, width, height).
fn occupied_columns(voxels: &touvigation::map::VoxelMap) -> Option<([f32; 2], u32, u32, Vec<u8>)> {
    use touvigation::map::{Occupancy, BLOCK_SIDE, VOXEL_M};
    let columns = voxels.columns();
    let (bx0, bx1) = (columns.iter().map(|c| c.0).min()?, columns.iter().map(|c| c.0).max()?);
    let (bz0, bz1) = (columns.iter().map(|c| c.1).min()?, columns.iter().map(|c| c.1).max()?);
    let (w, h) = (((bx1 - bx0 + 1) * BLOCK_SIDE) as u32, ((bz1 - bz0 + 1) * BLOCK_SIDE) as u32);
    if w > 4000 || h > 4000 {
        return None;
    }
    let mut cells = vec![0u8; (w * h) as usize];
    let (x0, z0) = (bx0 * BLOCK_SIDE, bz0 * BLOCK_SIDE);
    for c in columns {
        voxels.for_each_known_in_column(c, |vx, _vy, vz, occ| {
            let k = ((vz - z0) as u32 * w + (vx - x0) as u32) as usize;
            if let Some(cell) = cells.get_mut(k) {
                *cell = match occ {
                    Occupancy::Occupied => CELL_OBSTACLE,
                    _ if *cell == CELL_OBSTACLE => CELL_OBSTACLE,
                    _ => CELL_FREE,
                };
            }
        });
    }
    Some(([x0 as f32 * VOXEL_M, z0 as f32 * VOXEL_M], w, h, cells))
}
