//! The software renderer: capsules ray-cast through a camera's per-pixel
//! rays, with a depth buffer and a part-id buffer.
//!
//! Why ray casting and not triangle rasterisation: the camera has lens
//! distortion (Brown–Conrady), under which straight edges in the scene are
//! curves in the image. Casting, for every pixel, the undistorted ray of
//! that pixel's centre ([`vbhas_motion::camera::Distortion::undistort`], done once per camera in
//! [`View::new`]) shows at each pixel exactly what the lens model puts there,
//! the same model [`Camera::project`] uses for the truth, with no
//! tessellation. Capsules have a closed-form ray intersection, so the depth
//! per pixel is exact, which the occlusion flags need. Each capsule is only
//! tested on the pixels of its projected bounding box, so the cost is the
//! body's area in the image, not the image's.
//!
//! The rays are kept as `(x, y, 1)` in the camera frame, so the ray
//! parameter of a hit is its camera depth `Z`.

use crate::body::{all_parts, j, BodyPose, Material, PART_COUNT};
use crate::look::{self, cell_noise, Light, Look, RenderParams, HEADLAMP_REFERENCE_M};
use crate::{RenderError, Result};
use glam::{DMat3, DVec3, Mat3, Vec3};
use image::RgbImage;
use vbhas_motion::camera::Camera;

/// No part at this pixel.
const NO_PART: u8 = u8::MAX;

/// Nearest depth a surface may have, metres (a camera inside a capsule sees
/// nothing of it rather than its inside).
const NEAR_M: f32 = 1e-3;

/// Light direction in the world: from above, in front and to the left
/// of a subject facing +Z [O].
const LIGHT_WORLD: [f64; 3] = [0.35, 0.8, 0.5];
/// Ambient and directional weights of the Lambert shading (spec 03-04 §8.1).
const AMBIENT: f32 = 0.6;
const DIFFUSE: f32 = 0.4;
/// Ambient share under the headlamp `[O]`: a dim room, so that the lamp's
/// fall-off with depth shows.
const HEADLAMP_AMBIENT: f32 = 0.15;

/// The light as shading needs it, in the camera frame.
#[derive(Debug, Clone, Copy)]
enum Lighting {
    /// Unit direction towards the light.
    Directional(Vec3),
    /// A point light at the optical centre.
    Headlamp,
}

/// A camera made ready to render: its per-pixel rays and its static
/// background.
#[derive(Debug, Clone)]
pub struct View {
    /// The camera.
    pub camera: Camera,
    /// Image `[width, height]`.
    pub size: [u32; 2],
    /// Which camera of a rig this is (seeds its background and noise).
    pub index: usize,
    /// Undistorted normalised `(x, y)` of each pixel centre, row-major;
    /// NaN where the lens model cannot be inverted (no scene point images
    /// there, so nothing is drawn).
    rays: Vec<[f32; 2]>,
    cam_from_world: DMat3,
    t: DVec3,
    light: Lighting,
    background: RgbImage,
}

impl View {
    /// Precomputes the rays of `camera` at `size` and the background that
    /// `params` asks for.
    ///
    /// # Errors
    /// [`RenderError::Invalid`] for an empty or huge image size.
    pub fn new(
        camera: &Camera,
        size: [u32; 2],
        index: usize,
        params: &RenderParams,
    ) -> Result<View> {
        let [w, h] = size;
        if w == 0 || h == 0 || w as u64 * h as u64 > 1 << 28 {
            return Err(RenderError::invalid(format!(
                "image size {w}x{h}: expected both sides positive and at most 2^28 pixels"
            )));
        }
        let k = &camera.intrinsics;
        let mut rays = Vec::with_capacity(w as usize * h as usize);
        for v in 0..h {
            for u in 0..w {
                let [xd, yd] = k.to_normalised(u as f64, v as f64);
                let ray = match camera.distortion.undistort(xd, yd) {
                    Ok([x, y]) => [x as f32, y as f32],
                    Err(_) => [f32::NAN, f32::NAN],
                };
                rays.push(ray);
            }
        }
        let r = camera.pose.rotation();
        // nalgebra stores column-major, the order from_cols_slice reads.
        let cam_from_world = DMat3::from_cols_slice(r.as_slice());
        let t = DVec3::new(camera.pose.t.x, camera.pose.t.y, camera.pose.t.z);
        let light = match params.light {
            Light::Directional => Lighting::Directional(
                (cam_from_world * DVec3::from_array(LIGHT_WORLD).normalize()).as_vec3(),
            ),
            Light::Headlamp => Lighting::Headlamp,
        };
        Ok(View {
            camera: *camera,
            size,
            index,
            rays,
            cam_from_world,
            t,
            light,
            background: look::background(params, index, size),
        })
    }

    /// A world point in the camera frame.
    pub fn to_camera(&self, x: DVec3) -> DVec3 {
        self.cam_from_world * x + self.t
    }

    /// The static background.
    pub fn background(&self) -> &RgbImage {
        &self.background
    }

    /// The pixel box `[x0, y0, x1, y1]` (inclusive) that holds the image of
    /// the camera-frame box `lo..hi`, or `None` when it lies behind the
    /// camera or off the image.
    fn pixel_box(&self, lo: Vec3, hi: Vec3) -> Option<[u32; 4]> {
        let [w, h] = self.size;
        if hi.z <= NEAR_M {
            return None;
        }
        let full = Some([0, 0, w - 1, h - 1]);
        if lo.z <= NEAR_M {
            // The box straddles the camera plane: its image is unbounded.
            return full;
        }
        // x/z and y/z are monotone in each coordinate for z > 0, so the
        // extremes over the box sit at its corners.
        let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for &x in &[lo.x, hi.x] {
            for &z in &[lo.z, hi.z] {
                let q = (x / z) as f64;
                x0 = x0.min(q);
                x1 = x1.max(q);
            }
        }
        for &y in &[lo.y, hi.y] {
            for &z in &[lo.z, hi.z] {
                let q = (y / z) as f64;
                y0 = y0.min(q);
                y1 = y1.max(q);
            }
        }
        let k = &self.camera.intrinsics;
        let dist = &self.camera.distortion;
        let (mut u0, mut u1, mut v0, mut v1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        let mut add = |x: f64, y: f64| {
            let [xd, yd] = dist.apply(x, y);
            let [u, v] = k.to_pixel(xd, yd);
            u0 = u0.min(u);
            u1 = u1.max(u);
            v0 = v0.min(v);
            v1 = v1.max(v);
        };
        let pad = if dist.is_none() {
            for (x, y) in [(x0, y0), (x1, y0), (x0, y1), (x1, y1)] {
                add(x, y);
            }
            0.5
        } else {
            // Under distortion the image of the rectangle is bounded by the
            // image of its edges; sample them, and pad for the bulge
            // between samples.
            const N: usize = 16;
            for i in 0..=N {
                let s = i as f64 / N as f64;
                let (x, y) = (x0 + (x1 - x0) * s, y0 + (y1 - y0) * s);
                add(x, y0);
                add(x, y1);
                add(x0, y);
                add(x1, y);
            }
            2.0
        };
        if !(u0.is_finite() && u1.is_finite() && v0.is_finite() && v1.is_finite()) {
            return full;
        }
        let (u0, v0) = ((u0 - pad).floor(), (v0 - pad).floor());
        let (u1, v1) = ((u1 + pad).ceil(), (v1 + pad).ceil());
        if u1 < 0.0 || v1 < 0.0 || u0 > (w - 1) as f64 || v0 > (h - 1) as f64 {
            return None;
        }
        Some([
            u0.max(0.0) as u32,
            v0.max(0.0) as u32,
            u1.min((w - 1) as f64) as u32,
            v1.min((h - 1) as f64) as u32,
        ])
    }
}

/// Per-frame working memory: depth, part ids and a blur accumulator, sized
/// for one image size so that a loop over frames allocates once.
#[derive(Debug, Clone)]
pub struct FrameBuffers {
    size: [u32; 2],
    /// Camera depth `Z` of the nearest surface per pixel (∞ for none).
    pub(crate) depth: Vec<f32>,
    /// Part id of the nearest surface per pixel.
    pub(crate) part: Vec<u8>,
    pub(crate) accum: Vec<u16>,
}

impl FrameBuffers {
    /// Buffers for images of `size`.
    pub fn new(size: [u32; 2]) -> FrameBuffers {
        let n = size[0] as usize * size[1] as usize;
        FrameBuffers {
            size,
            depth: vec![f32::INFINITY; n],
            part: vec![NO_PART; n],
            accum: Vec::new(),
        }
    }

    /// The part id at a pixel, if any surface is there.
    pub(crate) fn part_at(&self, x: u32, y: u32) -> Option<(usize, f32)> {
        let i = y as usize * self.size[0] as usize + x as usize;
        (self.part[i] != NO_PART).then(|| (self.part[i] as usize, self.depth[i]))
    }
}

/// One capsule in the camera frame, with what its intersection needs.
#[derive(Debug, Clone, Copy)]
struct CamCapsule {
    a: Vec3,
    ba: Vec3,
    r: f32,
    rr: f32,
    baba: f32,
    /// `(−a)·ba` and the ray-independent term of the cylinder's quadratic.
    baoa: f32,
    c: f32,
}

impl CamCapsule {
    fn new(a: Vec3, b: Vec3, r: f32) -> CamCapsule {
        let ba = b - a;
        let oa = -a;
        let baba = ba.dot(ba).max(1e-12);
        let baoa = ba.dot(oa);
        let oaoa = oa.dot(oa);
        CamCapsule {
            a,
            ba,
            r,
            rr: r * r,
            baba,
            baoa,
            c: baba * oaoa - baoa * baoa - r * r * baba,
        }
    }

    /// Depth of the nearest hit of the ray `(x, y, 1)` from the camera
    /// centre (Quílez's ray–capsule intersection, written for a ray that
    /// is not of unit length), or `None`.
    #[inline]
    fn hit(&self, rd: Vec3) -> Option<f32> {
        let oa = -self.a;
        let bard = self.ba.dot(rd);
        let rdoa = rd.dot(oa);
        let rdrd = rd.dot(rd);
        let a = self.baba * rdrd - bard * bard;
        let b = self.baba * rdoa - self.baoa * bard;
        let h = b * b - a * self.c;
        if h.is_nan() || h < 0.0 {
            return None;
        }
        let sphere = |oc: Vec3| {
            let b2 = rd.dot(oc);
            let c2 = oc.dot(oc) - self.rr;
            let h2 = b2 * b2 - rdrd * c2;
            (h2 >= 0.0).then(|| (-b2 - h2.sqrt()) / rdrd)
        };
        let t = if a > 1e-9 * self.baba * rdrd {
            let t = (-b - h.sqrt()) / a;
            let y = self.baoa + t * bard;
            if y > 0.0 && y < self.baba {
                Some(t)
            } else if y <= 0.0 {
                sphere(oa)
            } else {
                sphere(oa - self.ba)
            }
        } else {
            // Looking along the axis: the nearer cap is the answer.
            match (sphere(oa), sphere(oa - self.ba)) {
                (Some(p), Some(q)) => Some(p.min(q)),
                (p, q) => p.or(q),
            }
        };
        t.filter(|&t| t > NEAR_M)
    }

    /// Outward unit normal at the surface point `p`.
    #[inline]
    fn normal(&self, p: Vec3) -> Vec3 {
        // On the surface the distance to the axis is r: no normalisation.
        let y = ((p - self.a).dot(self.ba) / self.baba).clamp(0.0, 1.0);
        (p - (self.a + self.ba * y)) / self.r
    }
}

/// Colours of a marker: a centre in the camera frame, a squared radius.
#[derive(Debug, Clone, Copy)]
struct Marker {
    centre: Vec3,
    rr: f32,
    colour: [f32; 3],
}

/// Radius (for a 1.75 m subject) of the limb a joint's marker band goes
/// round; `None` for the trunk joints, whose markers are front patches,
/// and the head, which is coloured whole.
fn marker_band_radius(joint: usize) -> Option<f64> {
    use j::*;
    match joint {
        L_HIP | R_HIP => Some(0.09),
        L_KNEE | R_KNEE => Some(0.07),
        L_ANKLE | R_ANKLE => Some(0.052),
        L_SHOULDER | R_SHOULDER => Some(0.06),
        L_ELBOW | R_ELBOW => Some(0.05),
        L_WRIST | R_WRIST => Some(0.04),
        NECK => Some(0.05),
        _ => None,
    }
}

/// Half the width of a marker band along its limb, metres at 1.75 m: with
/// the band's radius this makes a block about 60 mm long, as spec 03-04
/// §8.1's 60 × 40 mm rectangles.
const MARKER_HALF_WIDTH_M: f64 = 0.03;

/// What is needed to shade one frame, in the camera frame.
struct Scene {
    capsules: [CamCapsule; PART_COUNT],
    /// Texture frame of each part: `p_local = m·p_cam + o`.
    tex: [(Mat3, Vec3); PART_COUNT],
    head_centre: Vec3,
    head_up: Vec3,
    forward: Vec3,
    markers: [Option<Marker>; 16],
}

fn scene(view: &View, pose: &BodyPose) -> Scene {
    let parts = all_parts();
    let world = pose.capsules();
    let capsules = std::array::from_fn(|i| {
        let (a, b, r) = world[i];
        CamCapsule::new(
            view.to_camera(a).as_vec3(),
            view.to_camera(b).as_vec3(),
            r as f32,
        )
    });
    // p_world = Rᵀ(p_cam − t); p_local = q⁻¹(p_world − origin).
    let world_from_cam = view.cam_from_world.transpose();
    let tex = std::array::from_fn(|i| {
        let jn = parts[i].frame_joint;
        let q_inv = DMat3::from_quat(pose.rotations[jn].inverse());
        let m = q_inv * world_from_cam;
        let o = q_inv * (-(world_from_cam * view.t) - pose.joints[jn]);
        (m.as_mat3(), o.as_vec3())
    });
    let head = world[5];
    let head_centre = view.to_camera(0.5 * (head.0 + head.1)).as_vec3();
    let head_up = (view.cam_from_world * (head.1 - head.0).normalize_or(DVec3::Y)).as_vec3();
    let fwd_world = pose.forward();
    let forward = (view.cam_from_world * fwd_world).as_vec3();
    let s = pose.scale;
    let markers = std::array::from_fn(|jt| {
        let colour = look::marker_colour(jt);
        let (centre, radius) = match (jt, marker_band_radius(jt)) {
            (_, Some(r)) => (
                pose.joints[jt],
                (r * r + MARKER_HALF_WIDTH_M * MARKER_HALF_WIDTH_M).sqrt() * s,
            ),
            (j::ROOT, None) => (pose.joints[jt] + fwd_world * (0.105 * s), 0.05 * s),
            (j::CHEST, None) => (pose.joints[jt] + fwd_world * (0.115 * s), 0.05 * s),
            _ => return None,
        };
        Some(Marker {
            centre: view.to_camera(centre).as_vec3(),
            rr: (radius * radius) as f32,
            colour,
        })
    });
    Scene {
        capsules,
        tex,
        head_centre,
        head_up,
        forward,
        markers,
    }
}

/// Renders `pose` through `view` into `out` (background, then the body):
/// no noise, no blur. Returns the number of pixels the body covers.
///
/// # Errors
/// [`RenderError::Invalid`] when `out` or `buffers` do not have the view's
/// size.
pub fn render_into(
    view: &View,
    pose: &BodyPose,
    look: Look,
    buffers: &mut FrameBuffers,
    out: &mut RgbImage,
) -> Result<usize> {
    let [w, h] = view.size;
    if out.dimensions() != (w, h) || buffers.size != view.size {
        return Err(RenderError::invalid(format!(
            "render target is {}x{} and buffers {}x{}, the camera's image {w}x{h}",
            out.width(),
            out.height(),
            buffers.size[0],
            buffers.size[1]
        )));
    }
    out.as_mut().copy_from_slice(view.background.as_raw());
    buffers.depth.fill(f32::INFINITY);
    buffers.part.fill(NO_PART);
    let sc = scene(view, pose);
    let stride = w as usize;
    let mut union: Option<[u32; 4]> = None;
    for (pid, cap) in sc.capsules.iter().enumerate() {
        // The capsule is the convex hull of its two end spheres, and so is
        // its image (seen from in front): the union of the spheres' boxes
        // bounds it, and is tighter than the capsule's own box when the
        // bone runs in depth.
        let b = cap.a + cap.ba;
        let r = Vec3::splat(cap.r);
        let boxes = [
            view.pixel_box(cap.a - r, cap.a + r),
            view.pixel_box(b - r, b + r),
        ];
        let bx = match boxes {
            [Some(p), Some(q)] => [
                p[0].min(q[0]),
                p[1].min(q[1]),
                p[2].max(q[2]),
                p[3].max(q[3]),
            ],
            // One end off the image or behind the camera: the hull may
            // still cross it, so fall back to the capsule's whole box.
            _ => match view.pixel_box(cap.a.min(b) - r, cap.a.max(b) + r) {
                Some(bx) => bx,
                None => continue,
            },
        };
        for y in bx[1]..=bx[3] {
            let row = y as usize * stride;
            for x in bx[0]..=bx[2] {
                let i = row + x as usize;
                let [rx, ry] = view.rays[i];
                if let Some(t) = cap.hit(Vec3::new(rx, ry, 1.0)) {
                    if t < buffers.depth[i] {
                        buffers.depth[i] = t;
                        buffers.part[i] = pid as u8;
                        union = Some(match union {
                            None => [x, y, x, y],
                            Some(u) => [u[0].min(x), u[1].min(y), u[2].max(x), u[3].max(y)],
                        });
                    }
                }
            }
        }
    }
    let Some(u) = union else {
        return Ok(0);
    };
    // Deferred shading: one colour per covered pixel, whatever the overdraw.
    let parts = all_parts();
    let pixels = out.as_mut();
    let mut covered = 0;
    for y in u[1]..=u[3] {
        let row = y as usize * stride;
        for x in u[0]..=u[2] {
            let i = row + x as usize;
            let pid = buffers.part[i];
            if pid == NO_PART {
                continue;
            }
            covered += 1;
            let pid = pid as usize;
            let [rx, ry] = view.rays[i];
            let p = Vec3::new(rx, ry, 1.0) * buffers.depth[i];
            let colour = shade(&sc, &parts[pid], pid, p, view.light, look);
            let px = &mut pixels[3 * i..3 * i + 3];
            for c in 0..3 {
                px[c] = colour[c].round().clamp(0.0, 255.0) as u8;
            }
        }
    }
    Ok(covered)
}

fn shade(
    sc: &Scene,
    part: &crate::body::PartSpec,
    pid: usize,
    p: Vec3,
    light: Lighting,
    look: Look,
) -> [f32; 3] {
    if look == Look::Silhouette {
        return look::SILHOUETTE;
    }
    let cap = &sc.capsules[pid];
    let n = cap.normal(p);
    let lambert = match light {
        Lighting::Directional(l) => AMBIENT + DIFFUSE * n.dot(l).max(0.0),
        Lighting::Headlamp => {
            // Lambert towards the eye, over the squared distance.
            let d = p.length();
            let facing = (-n.dot(p) / d).max(0.0);
            HEADLAMP_AMBIENT
                + (AMBIENT + DIFFUSE - HEADLAMP_AMBIENT)
                    * facing
                    * (HEADLAMP_REFERENCE_M / d).powi(2)
        }
    };
    let base = match look {
        Look::Natural => {
            let (m, o) = sc.tex[pid];
            let q = m * p + o;
            // Fine fabric grain (1 cm cells) over a coarser mottle (4 cm):
            // texture that morph-block tracking can lock on to (book §2.1.3).
            let salt = pid as u64 + 17;
            let fine = cell_noise(
                (q.x * 100.0).floor() as i32,
                (q.y * 100.0).floor() as i32,
                (q.z * 100.0).floor() as i32,
                salt,
            );
            let coarse = cell_noise(
                (q.x * 25.0).floor() as i32,
                (q.y * 25.0).floor() as i32,
                (q.z * 25.0).floor() as i32,
                salt + 1000,
            );
            let mut c = look::natural_colour(part.material, pid);
            if part.material == Material::Head {
                let d = p - sc.head_centre;
                let up = d.dot(sc.head_up);
                let front = d.dot(sc.forward);
                // Hair on the crown and the back of the head.
                if up > 0.02 * cap.r / 0.1 || front < -0.3 * cap.r {
                    c = look::HAIR;
                }
            }
            let f = 1.0 + 0.1 * fine + 0.06 * coarse;
            [c[0] * f, c[1] * f, c[2] * f]
        }
        _ => {
            let mut c = look::SUIT;
            if part.material == Material::Head {
                c = look::marker_colour(j::HEAD);
            } else {
                for &jt in part.attached {
                    if let Some(m) = &sc.markers[jt] {
                        if (p - m.centre).length_squared() < m.rr {
                            c = m.colour;
                            break;
                        }
                    }
                }
            }
            c
        }
    };
    [base[0] * lambert, base[1] * lambert, base[2] * lambert]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A capsule of zero length is a sphere: its hit depth is the sphere's.
    #[test]
    fn capsule_hits_match_a_sphere_and_a_cylinder() {
        let c = Vec3::new(0.1, -0.2, 3.0);
        let r = 0.5;
        let sphere = CamCapsule::new(c, c, r);
        for rd in [
            Vec3::new(0.0, 0.0, 1.0),
            Vec3::new(0.05, -0.1, 1.0),
            Vec3::new(0.2, 0.1, 1.0),
        ] {
            // |t·rd − c|² = r²
            let (a, b, cc) = (rd.dot(rd), -2.0 * rd.dot(c), c.dot(c) - r * r);
            let disc = b * b - 4.0 * a * cc;
            let expect = (disc >= 0.0).then(|| (-b - disc.sqrt()) / (2.0 * a));
            match (sphere.hit(rd), expect) {
                (Some(t), Some(e)) => assert!((t - e).abs() < 1e-5, "{t} {e}"),
                (None, None) => {}
                (t, e) => panic!("{rd}: {t:?} vs {e:?}"),
            }
        }
        // A horizontal bar at depth 4: a ray through its middle hits the
        // front of the cylinder, at depth 4 − r.
        let bar = CamCapsule::new(Vec3::new(-1.0, 0.0, 4.0), Vec3::new(1.0, 0.0, 4.0), 0.25);
        let t = bar.hit(Vec3::new(0.0, 0.0, 1.0)).unwrap();
        assert!((t - 3.75).abs() < 1e-5, "{t}");
        let n = bar.normal(Vec3::new(0.0, 0.0, t));
        assert!((n - Vec3::new(0.0, 0.0, -1.0)).length() < 1e-5);
        // Past its end cap: no hit.
        assert!(bar.hit(Vec3::new(0.4, 0.0, 1.0)).is_none());
        // Behind the camera: no hit.
        let behind = CamCapsule::new(Vec3::new(0.0, 0.0, -3.0), Vec3::new(0.0, 0.1, -3.0), 0.5);
        assert!(behind.hit(Vec3::new(0.0, 0.0, 1.0)).is_none());
    }
}
