//! `vbhas render`: synthetic video of a motion with exact ground truth.

use super::camera::parse_size;
use super::{parse_fps, usage, FrameRange, MotionInput};
use crate::io::{camera_folder_name, read_file, write_atomic};
use crate::msg;
use anyhow::Context;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use vbhas_motion::camera::{Camera, CameraDocument, NamedCamera, RigDocument};
use vbhas_motion::JointMap;
use vbhas_render::{
    contact_sheet, encode, render_sequence, thumbnail, Background, CameraSpec, Format, Job, Light,
    Look, RenderError, RenderParams, BLUR_SAMPLES,
};

/// Renders a motion as frames of a solid mannequin seen through a camera
/// (or every camera of a rig), with the ground truth beside them.
///
/// DIR/ receives `00000.png`, `00001.png`… (the motion's frame indices,
/// zero-padded; with --rig one subfolder per camera, `DIR/cam0/00000.png`),
/// `truth.track2d.json` (every vbhas16 joint's pixel in every frame and
/// camera, `ok` or `occluded` from the depth buffer), `truth.points3d.json`
/// (world joint positions, metres) and the cameras used (`camera.json` or
/// `rig.json`, with the image size rendered). Files appear only when the
/// whole render succeeded.
///
/// --fps resamples the motion first; --frames then picks frames of the
/// resampled motion. A frame that shows nothing of the subject gets a
/// warning; the run fails only when every frame is empty.
#[derive(clap::Args)]
#[command(after_help = "Examples:\n  \
    vbhas camera --eye 0,1.2,4 --look-at 0,1,0 -o cam.json && vbhas render walk.bvh --camera cam.json --out frames/\n  \
    vbhas render 131_01.bvh --camera cam.json --out frames/ --fps 30 --frames 0:60 --look markers --noise 2 --seed 7\n  \
    vbhas render walk.bvh --rig rig.json --out stereo/ --background clutter --blur\n  \
    vbhas render walk.bvh --camera cam.json --out frames/ --contact-sheet sheet.png --every 10\n  \
    vbhas render walk.bvh --camera cam.json --out f/ && vbhas overlay f/ f/truth.track2d.json --out check/")]
pub struct Args {
    #[command(flatten)]
    pub input: MotionInput,
    /// A camera document to render through (its image_size, or --size).
    #[arg(
        long,
        value_name = "CAM.json",
        required_unless_present = "rig",
        conflicts_with = "rig"
    )]
    pub camera: Option<PathBuf>,
    /// A rig document: render through every camera, one subfolder each.
    #[arg(long, value_name = "RIG.json")]
    pub rig: Option<PathBuf>,
    /// Output folder (created if missing).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// The subject's look.
    #[arg(long, value_enum, default_value = "natural")]
    pub look: LookArg,
    /// The static background.
    #[arg(long, value_enum, default_value = "plain")]
    pub background: BackgroundArg,
    /// The lighting: a distant light, or a lamp at the camera whose light
    /// falls with the square of the distance (nearer parts brighter, as
    /// `vbhas recon --solver book --frames` reads them).
    #[arg(long, value_enum, default_value = "directional")]
    pub light: LightArg,
    /// Additive Gaussian sensor noise, standard deviation in 8-bit levels.
    #[arg(long, value_name = "SIGMA", default_value_t = 0.0, value_parser = parse_sigma)]
    pub noise: f64,
    /// Motion blur: each frame averages 5 sub-frame renders spread over the
    /// frame time (centred on it).
    #[arg(long)]
    pub blur: bool,
    /// Seed of every random choice (background, noise).
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub seed: u64,
    /// Image size WxH; rescales the camera's intrinsics from its
    /// image_size (required when the camera document has none).
    #[arg(long, value_name = "WxH", value_parser = parse_size)]
    pub size: Option<[u32; 2]>,
    /// Resample the motion to this frame rate before rendering.
    #[arg(long, value_name = "FPS", value_parser = parse_fps)]
    pub fps: Option<f64>,
    /// Render frames A..B only: 0-based, half-open; `A:` and `:B` allowed.
    /// Files and truth keep the motion's frame numbers, so `vbhas track`
    /// and `vbhas capture` read such a folder with `--first-frame A`.
    #[arg(long, value_name = "A:B")]
    pub frames: Option<FrameRange>,
    /// Frame file format.
    #[arg(long, value_enum, default_value = "png")]
    pub format: FormatArg,
    /// Also write one picture of every Nth frame (all cameras of a rig
    /// side by side), PNG.
    #[arg(long, value_name = "SHEET.png")]
    pub contact_sheet: Option<PathBuf>,
    /// The N of --contact-sheet; by default the frames are spread so that
    /// the sheet holds at most 24 per camera.
    #[arg(long, value_name = "N", requires = "contact_sheet", value_parser = clap::value_parser!(u64).range(1..))]
    pub every: Option<u64>,
    /// A joint_map document naming the source joint of each vbhas16 joint,
    /// for skeletons no known naming fits.
    #[arg(long, value_name = "MAP.json")]
    pub joint_map: Option<PathBuf>,
}

/// `--look`.
#[derive(Clone, Copy, clap::ValueEnum)]
pub enum LookArg {
    /// Clothing colours with texture, skin on head and hands (book ch 2).
    Natural,
    /// Dark suit, a coloured block per joint, coloured head (ch 3, ch 4).
    Markers,
    /// A plain flat figure (book §2.2).
    Silhouette,
}

/// `--background`.
#[derive(Clone, Copy, clap::ValueEnum)]
pub enum BackgroundArg {
    /// One colour.
    Plain,
    /// Random texture.
    Noise,
    /// Textured shapes, some in clothing colours.
    Clutter,
}

/// `--light`.
#[derive(Clone, Copy, clap::ValueEnum)]
pub enum LightArg {
    /// From above, in front and to the left, with ambient light.
    Directional,
    /// A point light at the camera, full at 4 m, little ambient light.
    Headlamp,
}

/// `--format`.
#[derive(Clone, Copy, clap::ValueEnum)]
pub enum FormatArg {
    /// 8-bit PNG.
    Png,
    /// Linear float OpenEXR.
    Exr,
    /// JPEG, quality 92.
    Jpg,
}

fn parse_sigma(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v >= 0.0 => Ok(v),
        _ => Err(format!("expected a noise level ≥ 0, found '{s}'")),
    }
}

/// Tiles per camera a default contact sheet holds at most.
const SHEET_TILES: usize = 24;
/// Width of a contact sheet tile, pixels.
const SHEET_TILE_WIDTH: u32 = 160;

/// `camera` at `size`, its intrinsics scaled from `from` (pixel centres
/// at integer coordinates: `c' = (c + 0.5)·s − 0.5`).
fn resized(camera: &Camera, from: [u32; 2], size: [u32; 2]) -> Camera {
    let sx = size[0] as f64 / from[0] as f64;
    let sy = size[1] as f64 / from[1] as f64;
    let mut c = *camera;
    let k = &mut c.intrinsics;
    k.fx *= sx;
    k.skew *= sx;
    k.cx = (k.cx + 0.5) * sx - 0.5;
    k.fy *= sy;
    k.cy = (k.cy + 0.5) * sy - 0.5;
    c
}

/// The cameras to render through, as specs and as the documents to write.
fn cameras(args: &Args) -> anyhow::Result<Vec<(CameraSpec, CameraDocument)>> {
    let named: Vec<(String, CameraDocument, PathBuf)> = if let Some(path) = &args.camera {
        let doc = CameraDocument::from_json(&read_file(path)?)
            .with_context(|| path.display().to_string())?;
        vec![("cam0".to_string(), doc, path.clone())]
    } else if let Some(path) = &args.rig {
        let rig = RigDocument::from_json(&read_file(path)?)
            .with_context(|| path.display().to_string())?;
        rig.cameras().with_context(|| path.display().to_string())?;
        rig.cameras
            .into_iter()
            .map(|c| (c.name, c.camera, path.clone()))
            .collect()
    } else {
        return Err(usage("give --camera CAM.json or --rig RIG.json"));
    };
    named
        .into_iter()
        .map(|(name, doc, path)| {
            camera_folder_name(&name, &path)?;
            let camera = doc.camera().with_context(|| path.display().to_string())?;
            let (camera, size) = match (doc.image_size, args.size) {
                (Some(from), Some(size)) => (resized(&camera, from, size), size),
                (Some(size), None) => (camera, size),
                (None, Some(size)) => (camera, size),
                (None, None) => {
                    return Err(usage(format!(
                        "{}: camera {name:?} has no image_size; give --size WxH",
                        path.display()
                    )))
                }
            };
            // The camera as written is the camera the truth was projected
            // through: build the spec from the written document, so that
            // reading it back reproduces every truth pixel.
            let written = CameraDocument::from_camera(&camera, Some(size));
            let camera = written.camera()?;
            Ok((CameraSpec { name, camera, size }, written))
        })
        .collect()
}

/// Runs `vbhas render`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let motion_name = args.input.source().name();
    let in_file = |e: vbhas_motion::MotionError| e.in_file(&motion_name);
    let cams = cameras(&args)?;
    let mut motion = args.input.read()?;
    if let Some(fps) = args.fps {
        motion = motion.resample(fps).map_err(in_file)?;
    }
    let map = match &args.joint_map {
        Some(path) => JointMap::read(&motion.skeleton, path)?,
        None => JointMap::detect(&motion.skeleton).map_err(in_file)?,
    };
    let (start, end) = args
        .frames
        .unwrap_or(FrameRange {
            start: None,
            end: None,
        })
        .resolve(motion.frames());
    if start >= end || end > motion.frames() {
        anyhow::bail!(
            "{}: --frames {start}:{end} is empty or past the end of the motion's {} frames{}",
            motion_name.display(),
            motion.frames(),
            if args.fps.is_some() {
                " (after --fps)"
            } else {
                ""
            }
        );
    }
    let format = match args.format {
        FormatArg::Png => Format::Png,
        FormatArg::Exr => Format::Exr,
        FormatArg::Jpg => Format::Jpg,
    };
    let params = RenderParams {
        look: match args.look {
            LookArg::Natural => Look::Natural,
            LookArg::Markers => Look::Markers,
            LookArg::Silhouette => Look::Silhouette,
        },
        background: match args.background {
            BackgroundArg::Plain => Background::Plain,
            BackgroundArg::Noise => Background::Noise,
            BackgroundArg::Clutter => Background::Clutter,
        },
        light: match args.light {
            LightArg::Directional => Light::Directional,
            LightArg::Headlamp => Light::Headlamp,
        },
        noise_sigma: args.noise,
        blur_samples: if args.blur { BLUR_SAMPLES } else { 1 },
        seed: args.seed,
    };
    let rig = args.rig.is_some();
    let (specs, docs): (Vec<CameraSpec>, Vec<CameraDocument>) = cams.into_iter().unzip();

    // Everything goes to a staging folder inside DIR first and is renamed
    // into place at the end: a failed run leaves no frames behind.
    let mut staged = crate::io::StagedDir::new(&args.out)?;
    let staging = staged.staging_path().to_path_buf();
    let sub = |c: usize| -> PathBuf {
        if rig {
            PathBuf::from(&specs[c].name)
        } else {
            PathBuf::new()
        }
    };
    if rig {
        for c in 0..specs.len() {
            std::fs::create_dir_all(staging.join(sub(c)))
                .with_context(|| format!("{}: cannot create a folder", args.out.display()))?;
        }
    }
    let n = end - start;
    let every = args
        .every
        .map_or(n.div_ceil(SHEET_TILES).max(1), |e| e as usize);
    let thumbs: Mutex<Vec<(usize, usize, image::RgbImage)>> = Mutex::new(Vec::new());
    let mut written: Vec<PathBuf> = Vec::new();
    for c in 0..specs.len() {
        for k in start..end {
            written.push(sub(c).join(format!("{k:05}.{}", format.extension())));
        }
    }
    let job = Job {
        motion: &motion,
        map: &map,
        frames: (start, end),
        cameras: &specs,
        params,
    };
    let rendered = render_sequence(&job, |f| {
        let rel = sub(f.camera).join(format!("{:05}.{}", f.frame, format.extension()));
        let bytes = encode(f.image, format)?;
        let path = staging.join(&rel);
        std::fs::write(&path, bytes)
            .map_err(|e| RenderError::image(args.out.join(&rel), format!("cannot write: {e}")))?;
        if args.contact_sheet.is_some() && (f.frame - start) % every == 0 {
            let t = thumbnail(f.image, SHEET_TILE_WIDTH);
            thumbs
                .lock()
                .map_err(|_| RenderError::invalid("a render thread failed"))?
                .push((f.frame, f.camera, t));
        }
        Ok(())
    })
    .with_context(|| motion_name.display().to_string())?;

    for &(c, k) in &rendered.empty {
        msg::warn(format_args!(
            "frame {k}, camera {:?}: the camera sees nothing of the subject",
            specs[c].name
        ));
    }
    if rendered.empty.len() == n * specs.len() {
        anyhow::bail!(
            "{}: the camera{} {} see{} nothing of the subject in any of the {n} frames; \
             nothing written (check the eye, look-at and the motion's position)",
            motion_name.display(),
            if specs.len() > 1 { "s" } else { "" },
            specs
                .iter()
                .map(|s| format!("{:?}", s.name))
                .collect::<Vec<_>>()
                .join(", "),
            if specs.len() > 1 { "" } else { "s" },
        );
    }

    // Truth and cameras, then every file into place.
    for rel in written {
        staged.adopt(rel);
    }
    staged.put(
        Path::new("truth.track2d.json"),
        rendered.track2d.to_json()?.as_bytes(),
    )?;
    staged.put(
        Path::new("truth.points3d.json"),
        rendered.points3d.to_json()?.as_bytes(),
    )?;
    if rig {
        let rig_doc = RigDocument {
            cameras: specs
                .iter()
                .zip(docs)
                .map(|(s, camera)| NamedCamera {
                    name: s.name.clone(),
                    camera,
                })
                .collect(),
        };
        staged.put(Path::new("rig.json"), rig_doc.to_json()?.as_bytes())?;
    } else {
        staged.put(Path::new("camera.json"), docs[0].to_json()?.as_bytes())?;
    }
    staged.commit()?;
    if let Some(sheet_path) = &args.contact_sheet {
        let mut tiles = thumbs
            .into_inner()
            .map_err(|_| anyhow::anyhow!("a render thread failed"))?;
        tiles.sort_by_key(|t| (t.0, t.1));
        let images: Vec<image::RgbImage> = tiles.into_iter().map(|t| t.2).collect();
        let columns = specs.len() * (6 / specs.len()).max(1);
        let sheet = contact_sheet(&images, columns)?;
        let bytes = encode(&sheet, Format::Png)?;
        write_atomic(sheet_path, &bytes)?;
    }
    msg::info(format_args!(
        "{}: {n} frames × {} camera(s) written to {}",
        motion_name.display(),
        specs.len(),
        args.out.display()
    ));
    Ok(())
}
