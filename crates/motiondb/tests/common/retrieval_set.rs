//! The labelled retrieval set of issue 6 item 3, shared by the retrieval
//! tests and the library benchmark: the Xia style clips (content from the
//! file name) and the action segments of CMU 86_01 and 86_09 cut at the
//! hand-made cut points of `fixtures/cmu86/mocap.txt` (as its segtruth
//! files hold them), each with four
//! augmented copies (mirror, 20 % slower, 20 % faster, small noise) so every
//! class has at least five members.

use std::path::{Path, PathBuf};
use vbhas_motion::{read_asf_amc, read_bvh, AsfReadOptions, BvhReadOptions, Motion};
use vbhas_motiondb::{ClipFeatures, SegTruth, ANALYSIS_FPS};

/// A file under the repository's fixtures.
pub fn fixture(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../fixtures")
        .join(rel)
}

/// One clip of the set.
pub struct Clip {
    /// Class (content label).
    pub class: String,
    /// Which base clip it was made from (copies share it).
    pub base: usize,
    /// `orig`, `mirror`, `slow`, `fast`, `noise`.
    pub variant: &'static str,
    /// Its features.
    pub features: ClipFeatures,
}

/// The Xia content ids of the fixtures (1-based into xia_dataset.yml's
/// `content_full_names`: 01 walk_s1, 13 run, 16 jump_1, 18 punch_r).
fn xia_class(id: &str) -> &'static str {
    match id {
        "01" => "walk",
        "13" => "run",
        "16" => "jump",
        "18" => "punch",
        _ => panic!("unknown Xia content id {id}"),
    }
}

/// Hand-made segments `(label, [start, end))` of a CMU 86 trial, 0-based:
/// split at the hand cuts of its committed segtruth (made from
/// `mocap.txt`; `tests/cmu86.rs` checks they agree), each labelled by the
/// action it starts.
pub fn cmu86_segments(trial: &str) -> Vec<(String, usize, usize)> {
    let path = fixture(&format!("cmu86/86_{trial}.segtruth.json"));
    let truth = SegTruth::from_json(&std::fs::read(&path).unwrap()).unwrap();
    let label = |l: &Option<String>| l.clone().expect("labelled transition");
    let mut out = Vec::new();
    let mut start = 0;
    for t in &truth.transitions {
        let cut = t.cut.expect("hand cut");
        out.push((label(&t.from), start, cut));
        start = cut;
    }
    let last = truth.transitions.last().map_or(&None, |t| &t.to);
    out.push((label(last), start, truth.frames));
    out
}

/// `m` played `factor` times slower (1.2) or faster (0.8), at the analysis
/// rate.
fn warped(m: &Motion, factor: f64) -> Motion {
    let mut w = m.resample(ANALYSIS_FPS * factor).unwrap();
    w.frame_time = 1.0 / ANALYSIS_FPS;
    w
}

/// Features with Gaussian noise of σ = `sigma` (radians, leg lengths) on
/// every value, from `seed`.
pub fn noisy(f: &ClipFeatures, sigma: f64, seed: u64) -> ClipFeatures {
    let mut state = seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) | 1;
    let mut uniform = move || {
        state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = state;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut out = f.clone();
    for level in &mut out.levels {
        for v in level.iter_mut() {
            let (u, w) = (uniform().max(1e-12), uniform());
            *v += sigma * (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * w).cos();
        }
    }
    out
}

/// The base motions: (class, motion at the analysis rate).
pub fn base_motions() -> Vec<(String, Motion)> {
    let mut out = Vec::new();
    let mut names: Vec<PathBuf> = std::fs::read_dir(fixture("style-xia"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "bvh"))
        .collect();
    names.sort();
    for p in names {
        let stem = p.file_stem().unwrap().to_str().unwrap().to_string();
        let id = stem.split('_').nth(1).unwrap();
        let m = read_bvh(&p, BvhReadOptions::default()).unwrap();
        out.push((xia_class(id).to_string(), m.resample(ANALYSIS_FPS).unwrap()));
    }
    let asf = fixture("cmu86/86.asf");
    for trial in ["01", "09"] {
        let m = read_asf_amc(
            &asf,
            &fixture(&format!("cmu86/86_{trial}.amc")),
            AsfReadOptions::default(),
        )
        .unwrap();
        for (label, a, b) in cmu86_segments(trial) {
            let b = b.min(m.frames());
            let clip = m.slice(a, b).unwrap().resample(ANALYSIS_FPS).unwrap();
            let class = if label == "leg_kick" {
                "kick".to_string()
            } else {
                label
            };
            out.push((class, clip));
        }
    }
    out
}

/// The whole set: every base clip and its four copies.
pub fn retrieval_set() -> Vec<Clip> {
    let mut out = Vec::new();
    for (base, (class, m)) in base_motions().into_iter().enumerate() {
        let orig = ClipFeatures::from_motion(&m, None).unwrap();
        let variants = [
            ("orig", orig.clone()),
            ("mirror", orig.mirrored()),
            (
                "slow",
                ClipFeatures::from_motion(&warped(&m, 1.2), None).unwrap(),
            ),
            (
                "fast",
                ClipFeatures::from_motion(&warped(&m, 0.8), None).unwrap(),
            ),
            ("noise", noisy(&orig, 0.02, base as u64 + 1)),
        ];
        for (variant, features) in variants {
            out.push(Clip {
                class: class.clone(),
                base,
                variant,
                features,
            });
        }
    }
    out
}
