//! `vbhas calib rectify`: a stereo pair's images resampled so that
//! corresponding points share their row (book 4.3.3; Bouguet's
//! `rectify_stereo_pair.m`, OpenCV's `stereoRectify` +
//! `initUndistortRectifyMap` + `remap`).

use crate::cmd::usage;
use crate::io::{camera_folder_name, read_file, StagedDir};
use crate::msg;
use std::path::{Path, PathBuf};
use vbhas_calib::{
    rectification_map, rectify_pair, remap_into, CalibError, Camera, CameraDocument, NamedCamera,
    RigDocument,
};

/// Rectifies image pairs of two cameras of a rig: each camera turned by
/// Bouguet's rectification, lens distortion removed, one common K, so that
/// a point of the world lies on the same row of both rectified images (a
/// stereo matcher then searches along rows).
///
/// Give either two frame folders, LEFT_DIR RIGHT_DIR (frames paired in
/// natural order of their names, as `vbhas render --rig` writes them), or
/// image files in pairs, LEFT1 RIGHT1 LEFT2 RIGHT2 … Every image must have
/// its camera's image_size. DIR receives `LEFT/NAME.png` and
/// `RIGHT/NAME.png` (the camera names, each frame's file stem) and
/// `rectified.rig.json`: the two rectified pinhole cameras (no distortion,
/// common K, same world), for triangulating rectified pixels. Rectified
/// pixels whose ray misses the source image are black. Files appear only
/// when every pair succeeded.
#[derive(clap::Args)]
#[command(after_help = "Examples:\n  \
    vbhas calib rectify --rig stereo/rig.json stereo/cam0 stereo/cam1 -o rect/\n  \
    vbhas calib rectify --rig rig.json --pair left,right left01.png right01.png -o rect/")]
pub struct RectifyArgs {
    /// The rig document with the two cameras.
    #[arg(long, value_name = "RIG.json")]
    pub rig: PathBuf,
    /// The left and right cameras, by name; needed when the rig has more
    /// than two.
    #[arg(long, value_name = "LEFT,RIGHT")]
    pub pair: Option<String>,
    /// Two frame folders, or images in left, right pairs.
    #[arg(value_name = "IMAGES", num_args = 2.., required = true)]
    pub images: Vec<PathBuf>,
    /// Output folder (created if missing).
    #[arg(short, long, value_name = "DIR")]
    pub output: PathBuf,
}

/// A camera of the rig: its name, the camera and its image size.
type RigCamera<'a> = (&'a str, Camera, Option<[u32; 2]>);

/// The two cameras of `rig` that `pair` names (or its only two).
fn pick<'a>(
    rig: &'a RigDocument,
    pair: Option<&str>,
    path: &Path,
) -> anyhow::Result<[RigCamera<'a>; 2]> {
    let cams = rig
        .cameras()
        .map_err(|e| CalibError::from(e).in_file(path))?;
    let names: Vec<&str> = cams.iter().map(|c| c.0).collect();
    let (a, b) = match pair {
        Some(p) => match p.split_once(',') {
            Some((a, b))
                if !a.trim().is_empty() && !b.trim().is_empty() && a.trim() != b.trim() =>
            {
                (a.trim(), b.trim())
            }
            _ => return Err(usage("--pair needs two different camera names LEFT,RIGHT")),
        },
        None if cams.len() == 2 => (cams[0].0, cams[1].0),
        None => {
            return Err(usage(format!(
                "{}: the rig has {} cameras ({}); choose two with --pair LEFT,RIGHT",
                path.display(),
                cams.len(),
                names.join(", ")
            )))
        }
    };
    let find = |name: &str| {
        cams.iter()
            .position(|c| c.0 == name)
            .map(|i| (cams[i].0, cams[i].1, rig.cameras[i].camera.image_size))
            .ok_or_else(|| {
                anyhow::anyhow!(
                    "{}: the rig has no camera '{name}' (it has {})",
                    path.display(),
                    names.join(", ")
                )
            })
    };
    Ok([find(a)?, find(b)?])
}

/// The image pairs the positional arguments name.
fn pairs(images: &[PathBuf]) -> anyhow::Result<Vec<[PathBuf; 2]>> {
    if let [l, r] = images {
        if l.is_dir() || r.is_dir() {
            if !(l.is_dir() && r.is_dir()) {
                return Err(usage(
                    "give two frame folders, or image files in left, right pairs, not a mix",
                ));
            }
            let (fl, fr) = (vbhas_render::frame_paths(l)?, vbhas_render::frame_paths(r)?);
            if fl.len() != fr.len() {
                anyhow::bail!(
                    "{} has {} frames but {} has {}: frames are paired by their order",
                    l.display(),
                    fl.len(),
                    r.display(),
                    fr.len()
                );
            }
            return Ok(fl.into_iter().zip(fr).map(|(a, b)| [a, b]).collect());
        }
    }
    if images.len() % 2 != 0 {
        return Err(usage(format!(
            "{} images: give them in left, right pairs",
            images.len()
        )));
    }
    if let Some(d) = images.iter().find(|p| p.is_dir()) {
        return Err(usage(format!(
            "{}: a folder among image pairs; give two folders only, or images only",
            d.display()
        )));
    }
    Ok(images
        .chunks_exact(2)
        .map(|c| [c[0].clone(), c[1].clone()])
        .collect())
}

/// Runs `vbhas calib rectify`.
pub fn run(args: RectifyArgs) -> anyhow::Result<()> {
    let rig = RigDocument::from_json(&read_file(&args.rig)?)
        .map_err(|e| CalibError::from(e).in_file(&args.rig))?;
    let picked = pick(&rig, args.pair.as_deref(), &args.rig)?;
    for (name, _, _) in &picked {
        camera_folder_name(name, &args.rig)?;
    }
    let pairs = pairs(&args.images)?;
    let rect = rectify_pair(&picked[0].1, &picked[1].1).map_err(|e| e.in_file(&args.rig))?;
    let r = &rect.rectification;
    let turned = [(&rect.left, &r.r_left), (&rect.right, &r.r_right)];
    let mut staged = StagedDir::new(&args.output)?;
    let mut maps: [Option<vbhas_calib::RectificationMap>; 2] = [None, None];
    let mut sizes = [[0u32; 2]; 2];
    let mut stems = std::collections::HashSet::new();
    for pair in &pairs {
        for (side, path) in pair.iter().enumerate() {
            let (name, camera, size) = &picked[side];
            let img = vbhas_render::read_frame(path)?;
            let found = [img.width(), img.height()];
            let want = size.unwrap_or(found);
            if found != want {
                anyhow::bail!(
                    "{}: the image is {}x{} px, but camera '{name}' of {} has {}x{} px images",
                    path.display(),
                    found[0],
                    found[1],
                    args.rig.display(),
                    want[0],
                    want[1]
                );
            }
            let map = match &mut maps[side] {
                Some(m) if [m.width, m.height] == found => m,
                Some(_) => anyhow::bail!(
                    "{}: the image is {}x{} px, unlike the camera's earlier images",
                    path.display(),
                    found[0],
                    found[1]
                ),
                slot => {
                    sizes[side] = found;
                    slot.insert(rectification_map(camera, turned[side].1, &r.k, found))
                }
            };
            let mut out = image::RgbImage::new(found[0], found[1]);
            remap_into(&img, map, &mut out)?;
            let stem = path
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default();
            let rel = Path::new(name).join(format!("{stem}.png"));
            if !stems.insert(rel.clone()) {
                anyhow::bail!(
                    "{}: a second image named {stem} for camera '{name}'",
                    path.display()
                );
            }
            staged.put(
                &rel,
                &vbhas_render::encode(&out, vbhas_render::Format::Png)?,
            )?;
        }
    }
    let doc = RigDocument {
        cameras: (0..2)
            .map(|side| NamedCamera {
                name: picked[side].0.to_string(),
                camera: CameraDocument::from_camera(turned[side].0, Some(sizes[side])),
            })
            .collect(),
    };
    staged.put(Path::new("rectified.rig.json"), doc.to_json()?.as_bytes())?;
    staged.commit()?;
    let b = r.p_right[(0, 3)] / r.k.fx;
    msg::info(format_args!(
        "rectify: {} pair(s) of '{}' and '{}'; common f {:.3} px, centre ({:.3}, {:.3}), \
         baseline {:.4} m along x",
        pairs.len(),
        picked[0].0,
        picked[1].0,
        r.k.fx,
        r.k.cx,
        r.k.cy,
        b.abs()
    ));
    Ok(())
}
