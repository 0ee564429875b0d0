//! Reconstruction error against compression ratio: refine (ours, the
//! default), the book's LCS and uniform sampling, for fixture clips
//! (docs/keyframes.md).
//!
//! `cargo run --release -p vbhas-motiondb --example keyframe_table [-- --png docs/keyframes.png]`
//! prints a Markdown table and, with `--png`, draws it.

use std::path::{Path, PathBuf};
use vbhas_motion::{read_asf_amc, read_bvh, AsfReadOptions, BvhReadOptions, Motion};
use vbhas_motiondb::{
    extract_keyframes, reconstruct, reconstruction_error, uniform_keyframes, Interp,
    KeyframeMethod, KeyframeParams, ReconstructionError, Target,
};

const RATIOS: [f64; 8] = [5.0, 8.0, 10.0, 15.0, 20.0, 25.0, 30.0, 40.0];

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures")
}

fn clips() -> Vec<(String, Motion)> {
    let f = fixtures();
    let mut out = vec![(
        "131_01".to_string(),
        read_bvh(&f.join("cmu-misc/131_01.bvh"), BvhReadOptions::default()).expect("131_01"),
    )];
    out.push((
        "86_01".to_string(),
        read_asf_amc(
            &f.join("cmu86/86.asf"),
            &f.join("cmu86/86_01.amc"),
            AsfReadOptions::default(),
        )
        .expect("86_01"),
    ));
    out
}

/// One ratio's errors.
struct Row {
    /// Key-frames refine and uniform sampling use (the target count).
    n: usize,
    /// Key-frames LCS reached.
    n_lcs: usize,
    refine: ReconstructionError,
    lcs: ReconstructionError,
    uniform: ReconstructionError,
}

fn error_of(m: &Motion, keys: &[usize]) -> ReconstructionError {
    reconstruction_error(m, &reconstruct(m, keys, Interp::Pchip).unwrap()).unwrap()
}

fn row(m: &Motion, ratio: f64) -> Row {
    let ours = extract_keyframes(m, None, Target::Ratio(ratio), &KeyframeParams::default())
        .expect("key-frames");
    let lcs_params = KeyframeParams {
        method: KeyframeMethod::Lcs,
        ..Default::default()
    };
    let lcs = extract_keyframes(m, None, Target::Ratio(ratio), &lcs_params).expect("key-frames");
    let n = ours.keyframes.len();
    Row {
        n,
        n_lcs: lcs.keyframes.len(),
        refine: error_of(m, &ours.keyframes),
        lcs: error_of(m, &lcs.keyframes),
        uniform: error_of(m, &uniform_keyframes(m.frames(), n)),
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let png = args
        .iter()
        .position(|a| a == "--png")
        .and_then(|i| args.get(i + 1))
        .map(PathBuf::from);
    let mut series = Vec::new();
    println!(
        "| clip | frames | ratio | key-frames (LCS) | refine [O] mm | LCS mm | uniform mm | refine [O] deg | LCS deg | uniform deg |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for (name, m) in clips() {
        let mut pts = Vec::new();
        for r in RATIOS {
            let w = row(&m, r);
            println!(
                "| {name} | {} | {r} | {} ({}) | **{:.1}** | {:.1} | {:.1} | **{:.2}** | {:.2} | {:.2} |",
                m.frames(),
                w.n,
                w.n_lcs,
                w.refine.position_mm,
                w.lcs.position_mm,
                w.uniform.position_mm,
                w.refine.angle_deg,
                w.lcs.angle_deg,
                w.uniform.angle_deg
            );
            pts.push((
                m.frames() as f64 / w.n as f64,
                w.refine.position_mm,
                m.frames() as f64 / w.n_lcs as f64,
                w.lcs.position_mm,
                w.uniform.position_mm,
            ));
        }
        series.push((name, pts));
    }
    if let Some(path) = png {
        plot::draw(&path, &series);
        eprintln!("wrote {}", path.display());
    }
}

mod plot {
    //! A small line plot into a PNG, drawn pixel by pixel (no font: the
    //! legend is in docs/keyframes.md).
    use image::{Rgb, RgbImage};
    use std::path::Path;

    /// A clip's name and its (ratio, refine mm, LCS ratio, LCS mm,
    /// uniform mm) points (uniform at refine's ratio).
    pub type Series = (String, Vec<(f64, f64, f64, f64, f64)>);

    const W: u32 = 800;
    const H: u32 = 500;
    const M: f64 = 50.0;

    /// Solid, dashed, or dotted.
    #[derive(Clone, Copy, PartialEq)]
    enum Style {
        Solid,
        Dashed,
        Dotted,
    }

    fn line(img: &mut RgbImage, a: (f64, f64), b: (f64, f64), c: Rgb<u8>, style: Style) {
        let steps = ((b.0 - a.0).abs().max((b.1 - a.1).abs()) as usize).max(1);
        for i in 0..=steps {
            if style == Style::Dashed && (i / 6) % 2 == 1
                || style == Style::Dotted && (i / 2) % 3 != 0
            {
                continue;
            }
            let t = i as f64 / steps as f64;
            let (x, y) = (a.0 + (b.0 - a.0) * t, a.1 + (b.1 - a.1) * t);
            for dx in -1i64..=1 {
                for dy in -1i64..=1 {
                    let (px, py) = (x as i64 + dx, y as i64 + dy);
                    if px >= 0 && py >= 0 && (px as u32) < W && (py as u32) < H {
                        img.put_pixel(px as u32, py as u32, c);
                    }
                }
            }
        }
    }

    /// Error (mm, y) against compression ratio (x, 0–45): solid refine,
    /// dashed uniform, dotted LCS; one colour per clip; grid every 5 in x and
    /// every 10 mm in y.
    pub fn draw(path: &Path, series: &[Series]) {
        let ymax = series
            .iter()
            .flat_map(|(_, p)| p.iter().map(|q| q.1.max(q.3).max(q.4)))
            .fold(10.0f64, f64::max);
        let ymax = (ymax / 10.0).ceil() * 10.0;
        let xmax = 45.0;
        let to = |x: f64, y: f64| {
            (
                M + x / xmax * (W as f64 - 2.0 * M),
                H as f64 - M - y / ymax * (H as f64 - 2.0 * M),
            )
        };
        let mut img = RgbImage::from_pixel(W, H, Rgb([255, 255, 255]));
        let grey = Rgb([220, 220, 220]);
        for i in 0..=9 {
            let x = i as f64 * 5.0;
            line(&mut img, to(x, 0.0), to(x, ymax), grey, Style::Solid);
        }
        let mut y = 0.0;
        while y <= ymax {
            line(&mut img, to(0.0, y), to(xmax, y), grey, Style::Solid);
            y += 10.0;
        }
        let black = Rgb([0, 0, 0]);
        line(&mut img, to(0.0, 0.0), to(xmax, 0.0), black, Style::Solid);
        line(&mut img, to(0.0, 0.0), to(0.0, ymax), black, Style::Solid);
        let colours = [Rgb([200, 30, 30]), Rgb([30, 80, 200]), Rgb([30, 150, 60])];
        for (s, (_, pts)) in series.iter().enumerate() {
            let c = colours[s % colours.len()];
            for w in pts.windows(2) {
                let (p, q) = (w[0], w[1]);
                line(&mut img, to(p.0, p.1), to(q.0, q.1), c, Style::Solid);
                line(&mut img, to(p.0, p.4), to(q.0, q.4), c, Style::Dashed);
                line(&mut img, to(p.2, p.3), to(q.2, q.3), c, Style::Dotted);
            }
        }
        img.save(path).expect("cannot write the PNG");
    }
}
