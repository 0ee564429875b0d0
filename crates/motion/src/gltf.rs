//! glTF 2.0 export: a motion as a skinned skeleton with one animation, in a
//! binary `.glb` or a self-contained `.gltf` (the buffer embedded as a base64
//! data URI).
//!
//! glTF is the format viewers, game engines and Blender open without plugins,
//! and it shares our frame: right-handed, Y up, metres, seconds. So nothing is
//! converted but precision: the motion's SI local transforms
//! ([`Motion::local_transforms`]) are written as `f32`.
//!
//! # What the file holds
//! - **Nodes.** Node `i` is skeleton node `i` (joints and end sites, same
//!   names, same tree). Its `translation` / `rotation` are frame 0's local
//!   transform, or, for a motion with no frames, the rest pose (offsets, no
//!   rotation). After them comes one node carrying the mesh and the skin; it
//!   is a scene root with no transform and is not a joint. A skeleton with
//!   several roots gets one more node, `Skeleton`, as their common parent
//!   (a skin's joints must share a root).
//! - **Skin.** Every skeleton node is a joint (skin joint `i` = node `i`), so
//!   end sites become bones in Blender too. The bind pose is the skeleton's
//!   rest pose: identity rotations, offsets as translations; the inverse bind
//!   matrices are its inverse world transforms.
//! - **Mesh.** One primitive: an octahedral bone (as Blender draws bones) from
//!   every node to each child, bound rigidly to the parent joint, flat-shaded,
//!   with one grey material. Bones shorter than 0.1 mm get no geometry
//!   (CMU skeletons have zero-length ones); a skeleton with no bone long
//!   enough gets a small octahedron at its first root, so the mesh is never
//!   empty.
//! - **Animation** `motion`: for frame `k` a key at `k · frame_time`; a
//!   `rotation` channel (unit quaternions, signs continuous over time) for each
//!   joint with rotation channels and a `translation` channel for each joint
//!   with position channels (BVH position channels replace the offset), all
//!   `LINEAR`. A single-frame motion gets an animation of one key per channel
//!   (the pose, which importers like Blender keep as an action); a motion
//!   with no frames gets no animation.
//!
//! Everything lives in one buffer: vertex and index data in views with their
//! `target`, inverse bind matrices and the animation in views without one,
//! every view starting on a 4-byte boundary. The output passes the Khronos
//! glTF validator (`node tools/validate-gltf.mjs FILE`).

use crate::motion::{LocalTransform, Motion};
use crate::skeleton::Channel;
use crate::{MotionError, Result};
use base64::Engine as _;
use glam::{DMat4, DQuat, DVec3};
use gltf_json as json;
use json::accessor::{ComponentType, GenericComponentType, Type};
use json::validation::{Checked, USize64};
use std::collections::BTreeMap;
use std::path::Path;

/// Bones shorter than this (metres) get no mesh geometry: their octahedron
/// would collapse in `f32`.
const MIN_BONE_M: f64 = 1e-4;

/// Radius (metres) of the octahedron a skeleton with no usable bone gets.
const MARKER_RADIUS_M: f64 = 0.05;

/// Where the octahedral bone is widest, as a fraction of its length.
const BONE_WAIST: f64 = 0.15;

/// The bone's widest radius, as a fraction of its length.
const BONE_RADIUS: f64 = 0.1;

/// The two containers of a glTF 2.0 asset.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum GltfFormat {
    /// Binary glTF (`.glb`): a JSON chunk and a binary chunk in one file.
    Glb,
    /// JSON glTF (`.gltf`) with its buffer embedded as a base64 data URI, so
    /// it is one self-contained file too (a third larger than `.glb`).
    Gltf,
}

impl GltfFormat {
    /// The format a file name asks for by its extension, `.glb` or `.gltf`
    /// (any case); `None` for anything else.
    pub fn from_path(path: &Path) -> Option<Self> {
        let ext = path.extension()?.to_str()?;
        if ext.eq_ignore_ascii_case("glb") {
            Some(GltfFormat::Glb)
        } else if ext.eq_ignore_ascii_case("gltf") {
            Some(GltfFormat::Gltf)
        } else {
            None
        }
    }
}

/// The motion as a glTF 2.0 file in `format`: a skinned skeleton, a simple
/// bone mesh and one animation named `motion` (see the module documentation
/// for the exact content).
///
/// Errors when the motion is invalid ([`Motion::validate`]), when the skeleton
/// has more nodes than 16-bit joint indices can address, or when frame times
/// are too close together to stay strictly increasing in `f32`.
pub fn gltf_bytes(motion: &Motion, format: GltfFormat) -> Result<Vec<u8>> {
    motion.validate()?;
    let (root, bin) = build(motion)?;
    match format {
        GltfFormat::Glb => glb(&root, bin),
        GltfFormat::Gltf => {
            let mut root = root;
            let uri = format!(
                "data:application/octet-stream;base64,{}",
                base64::engine::general_purpose::STANDARD.encode(&bin)
            );
            root.buffers[0].uri = Some(uri);
            root.to_vec_pretty().map_err(json_error)
        }
    }
}

fn json_error(e: json::Error) -> MotionError {
    MotionError::invalid(format!("cannot write glTF JSON: {e}"))
}

fn index<T>(i: usize) -> Result<json::Index<T>> {
    u32::try_from(i)
        .map(json::Index::new)
        .map_err(|_| MotionError::invalid(format!("glTF index {i} does not fit 32 bits")))
}

/// The binary buffer and its views, each view starting 4-byte aligned.
#[derive(Default)]
struct Bin {
    data: Vec<u8>,
    views: Vec<json::buffer::View>,
    accessors: Vec<json::Accessor>,
}

impl Bin {
    fn view(
        &mut self,
        bytes: &[u8],
        target: Option<json::buffer::Target>,
        name: &str,
    ) -> Result<json::Index<json::buffer::View>> {
        while self.data.len() % 4 != 0 {
            self.data.push(0);
        }
        let offset = self.data.len();
        self.data.extend_from_slice(bytes);
        let i = index(self.views.len())?;
        self.views.push(json::buffer::View {
            buffer: json::Index::new(0),
            byte_length: USize64::from(bytes.len()),
            byte_offset: Some(USize64::from(offset)),
            byte_stride: None,
            name: Some(name.to_owned()),
            target: target.map(Checked::Valid),
            extensions: None,
            extras: Default::default(),
        });
        Ok(i)
    }

    #[allow(clippy::too_many_arguments)]
    fn accessor(
        &mut self,
        view: json::Index<json::buffer::View>,
        byte_offset: usize,
        count: usize,
        component: ComponentType,
        type_: Type,
        bounds: Option<(Vec<f32>, Vec<f32>)>,
        name: &str,
    ) -> Result<json::Index<json::Accessor>> {
        let i = index(self.accessors.len())?;
        let (min, max) = match bounds {
            Some((lo, hi)) => (Some(json::Value::from(lo)), Some(json::Value::from(hi))),
            None => (None, None),
        };
        self.accessors.push(json::Accessor {
            buffer_view: Some(view),
            byte_offset: (byte_offset > 0).then(|| USize64::from(byte_offset)),
            count: USize64::from(count),
            component_type: Checked::Valid(GenericComponentType(component)),
            extensions: None,
            extras: Default::default(),
            type_: Checked::Valid(type_),
            min,
            max,
            name: Some(name.to_owned()),
            normalized: false,
            sparse: None,
        });
        Ok(i)
    }
}

fn f32_bytes(values: impl IntoIterator<Item = f32>) -> Vec<u8> {
    values.into_iter().flat_map(f32::to_le_bytes).collect()
}

/// Per-component min and max of `vectors`, for accessor bounds.
fn bounds<const N: usize>(vectors: &[[f32; N]]) -> (Vec<f32>, Vec<f32>) {
    let mut lo = vec![f32::INFINITY; N];
    let mut hi = vec![f32::NEG_INFINITY; N];
    for v in vectors {
        for c in 0..N {
            lo[c] = lo[c].min(v[c]);
            hi[c] = hi[c].max(v[c]);
        }
    }
    (lo, hi)
}

fn vec3(v: DVec3) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

fn quat(q: DQuat) -> [f32; 4] {
    [q.x as f32, q.y as f32, q.z as f32, q.w as f32]
}

/// Flat-shaded triangles, each vertex bound to one joint.
#[derive(Default)]
struct BoneMesh {
    positions: Vec<[f32; 3]>,
    normals: Vec<[f32; 3]>,
    joints: Vec<u16>,
}

impl BoneMesh {
    /// A convex solid given by its vertices and triangles, wound outwards
    /// from `centre` (an interior point). Degenerate triangles are skipped,
    /// so no normal is ever NaN.
    fn add_convex(&mut self, vertices: &[DVec3], faces: &[[usize; 3]], centre: DVec3, joint: u16) {
        for f in faces {
            let (a, mut b, mut c) = (vertices[f[0]], vertices[f[1]], vertices[f[2]]);
            let mut n = (b - a).cross(c - a);
            let len = n.length();
            if !len.is_finite() || len <= 1e-12 {
                continue;
            }
            n /= len;
            if n.dot((a + b + c) / 3.0 - centre) < 0.0 {
                std::mem::swap(&mut b, &mut c);
                n = -n;
            }
            for v in [a, b, c] {
                self.positions.push(vec3(v));
                self.normals.push(vec3(n));
                self.joints.push(joint);
            }
        }
    }

    /// An octahedral bone from `a` to `b`; false (and nothing added) when it
    /// is shorter than [`MIN_BONE_M`].
    fn add_bone(&mut self, a: DVec3, b: DVec3, joint: u16) -> bool {
        let axis = b - a;
        let length = axis.length();
        if !length.is_finite() || length < MIN_BONE_M {
            return false;
        }
        let d = axis / length;
        let u = d.any_orthonormal_vector();
        let w = d.cross(u);
        let waist = a + d * (BONE_WAIST * length);
        let r = BONE_RADIUS * length;
        let mut v = vec![a, b];
        v.extend([u, w, -u, -w].map(|e| waist + e * r));
        let faces: Vec<[usize; 3]> = (0..4)
            .flat_map(|i| {
                let (p, q) = (2 + i, 2 + (i + 1) % 4);
                [[0, p, q], [1, q, p]]
            })
            .collect();
        self.add_convex(&v, &faces, waist, joint);
        true
    }

    /// A regular octahedron of radius `r` around `c`.
    fn add_marker(&mut self, c: DVec3, r: f64, joint: u16) {
        let v = [
            DVec3::X,
            DVec3::Y,
            DVec3::Z,
            -DVec3::X,
            -DVec3::Y,
            -DVec3::Z,
        ]
        .map(|e| c + e * r);
        let mut faces = Vec::new();
        for x in [0, 3] {
            for y in [1, 4] {
                for z in [2, 5] {
                    faces.push([x, y, z]);
                }
            }
        }
        self.add_convex(&v, &faces, c, joint);
    }
}

/// Local transforms of every frame, `frames × nodes`.
fn all_local_transforms(motion: &Motion) -> Result<Vec<LocalTransform>> {
    let n = motion.skeleton.joints.len();
    let mut out = vec![LocalTransform::default(); n * motion.frames()];
    for (k, row) in out.chunks_exact_mut(n.max(1)).enumerate() {
        motion.local_transforms_into(k, row)?;
    }
    Ok(out)
}

/// The glTF document (buffer without a URI) and its binary buffer.
fn build(motion: &Motion) -> Result<(json::Root, Vec<u8>)> {
    let skeleton = &motion.skeleton;
    let joints = &skeleton.joints;
    let n = joints.len();
    if n > usize::from(u16::MAX) {
        return Err(MotionError::invalid(format!(
            "glTF export supports at most {} skeleton nodes, found {n}",
            u16::MAX
        )));
    }
    let frames = motion.frames();
    let scale = skeleton.unit.metres();
    let locals = all_local_transforms(motion)?;
    let rest: Vec<LocalTransform> = if frames > 0 {
        locals[..n].to_vec()
    } else {
        joints
            .iter()
            .map(|j| LocalTransform {
                translation: j.offset * scale,
                rotation: DQuat::IDENTITY,
            })
            .collect()
    };
    // Bind pose: the skeleton's rest pose, so world transforms are pure
    // translations.
    let bind: Vec<DVec3> = skeleton
        .rest_positions()
        .into_iter()
        .map(|p| p * scale)
        .collect();

    let mut bin = Bin::default();

    // Mesh.
    let mut mesh = BoneMesh::default();
    let mut any_bone = false;
    for (c, j) in joints.iter().enumerate() {
        if let Some(p) = j.parent {
            // n ≤ u16::MAX, checked above.
            any_bone |= mesh.add_bone(bind[p], bind[c], p as u16);
        }
    }
    if !any_bone {
        let root = joints.iter().position(|j| j.parent.is_none()).unwrap_or(0);
        mesh.add_marker(bind[root], MARKER_RADIUS_M, root as u16);
    }
    let vertices = mesh.positions.len();
    let view = bin.view(
        &f32_bytes(mesh.positions.iter().flatten().copied()),
        Some(json::buffer::Target::ArrayBuffer),
        "positions",
    )?;
    let positions = bin.accessor(
        view,
        0,
        vertices,
        ComponentType::F32,
        Type::Vec3,
        Some(bounds(&mesh.positions)),
        "POSITION",
    )?;
    let view = bin.view(
        &f32_bytes(mesh.normals.iter().flatten().copied()),
        Some(json::buffer::Target::ArrayBuffer),
        "normals",
    )?;
    let normals = bin.accessor(
        view,
        0,
        vertices,
        ComponentType::F32,
        Type::Vec3,
        None,
        "NORMAL",
    )?;
    let joint_bytes: Vec<u8> = mesh
        .joints
        .iter()
        .flat_map(|&j| [j, 0, 0, 0])
        .flat_map(u16::to_le_bytes)
        .collect();
    let view = bin.view(
        &joint_bytes,
        Some(json::buffer::Target::ArrayBuffer),
        "joints",
    )?;
    let joints_0 = bin.accessor(
        view,
        0,
        vertices,
        ComponentType::U16,
        Type::Vec4,
        None,
        "JOINTS_0",
    )?;
    let view = bin.view(
        &f32_bytes((0..vertices).flat_map(|_| [1.0, 0.0, 0.0, 0.0])),
        Some(json::buffer::Target::ArrayBuffer),
        "weights",
    )?;
    let weights_0 = bin.accessor(
        view,
        0,
        vertices,
        ComponentType::F32,
        Type::Vec4,
        None,
        "WEIGHTS_0",
    )?;
    let (index_bytes, index_type): (Vec<u8>, _) = if vertices <= usize::from(u16::MAX) {
        let bytes = (0..vertices as u16).flat_map(u16::to_le_bytes).collect();
        (bytes, ComponentType::U16)
    } else {
        let count = u32::try_from(vertices)
            .map_err(|_| MotionError::invalid("mesh has too many vertices for glTF"))?;
        (
            (0..count).flat_map(u32::to_le_bytes).collect(),
            ComponentType::U32,
        )
    };
    let view = bin.view(
        &index_bytes,
        Some(json::buffer::Target::ElementArrayBuffer),
        "indices",
    )?;
    let indices = bin.accessor(view, 0, vertices, index_type, Type::Scalar, None, "indices")?;

    // Inverse bind matrices.
    let ibm = f32_bytes(bind.iter().flat_map(|&p| {
        DMat4::from_translation(-p)
            .to_cols_array()
            .map(|x| x as f32)
    }));
    let view = bin.view(&ibm, None, "inverse bind matrices")?;
    let ibm = bin.accessor(
        view,
        0,
        n,
        ComponentType::F32,
        Type::Mat4,
        None,
        "inverse bind matrices",
    )?;

    // Nodes.
    let mut nodes: Vec<json::Node> = joints
        .iter()
        .enumerate()
        .map(|(i, j)| {
            let children: Vec<json::Index<json::Node>> = skeleton
                .children(i)
                .map(|c| json::Index::new(c as u32))
                .collect();
            json::Node {
                children: (!children.is_empty()).then_some(children),
                name: Some(j.name.clone()),
                translation: Some(vec3(rest[i].translation)),
                rotation: Some(json::scene::UnitQuaternion(quat(positive_w(
                    rest[i].rotation.normalize(),
                )))),
                ..Default::default()
            }
        })
        .collect();
    let roots: Vec<json::Index<json::Node>> = joints
        .iter()
        .enumerate()
        .filter(|(_, j)| j.parent.is_none())
        .map(|(i, _)| json::Index::new(i as u32))
        .collect();
    let mesh_node = index(nodes.len())?;
    nodes.push(json::Node {
        mesh: Some(json::Index::new(0)),
        skin: Some(json::Index::new(0)),
        name: Some("Mannequin".to_owned()),
        ..Default::default()
    });
    let skeleton_root = if let [root] = roots[..] {
        root
    } else {
        let group = index(nodes.len())?;
        nodes.push(json::Node {
            children: Some(roots),
            name: Some("Skeleton".to_owned()),
            ..Default::default()
        });
        group
    };

    let animations = if frames > 0 {
        vec![animation(motion, &locals, &mut bin)?]
    } else {
        Vec::new()
    };

    let mut attributes = BTreeMap::new();
    attributes.insert(Checked::Valid(json::mesh::Semantic::Positions), positions);
    attributes.insert(Checked::Valid(json::mesh::Semantic::Normals), normals);
    attributes.insert(Checked::Valid(json::mesh::Semantic::Joints(0)), joints_0);
    attributes.insert(Checked::Valid(json::mesh::Semantic::Weights(0)), weights_0);

    let buffer_len = bin.data.len();
    let root = json::Root {
        asset: json::Asset {
            generator: Some(format!("vbhas {}", env!("CARGO_PKG_VERSION"))),
            ..Default::default()
        },
        accessors: std::mem::take(&mut bin.accessors),
        buffer_views: std::mem::take(&mut bin.views),
        buffers: vec![json::Buffer {
            byte_length: USize64::from(buffer_len),
            name: None,
            uri: None,
            extensions: None,
            extras: Default::default(),
        }],
        animations,
        materials: vec![json::Material {
            name: Some("Mannequin".to_owned()),
            pbr_metallic_roughness: json::material::PbrMetallicRoughness {
                base_color_factor: json::material::PbrBaseColorFactor([0.8, 0.8, 0.8, 1.0]),
                metallic_factor: json::material::StrengthFactor(0.0),
                roughness_factor: json::material::StrengthFactor(0.7),
                ..Default::default()
            },
            ..Default::default()
        }],
        meshes: vec![json::Mesh {
            extensions: None,
            extras: Default::default(),
            name: Some("Mannequin".to_owned()),
            primitives: vec![json::mesh::Primitive {
                attributes,
                extensions: None,
                extras: Default::default(),
                indices: Some(indices),
                material: Some(json::Index::new(0)),
                mode: Checked::Valid(json::mesh::Mode::Triangles),
                targets: None,
            }],
            weights: None,
        }],
        skins: vec![json::Skin {
            extensions: None,
            extras: Default::default(),
            inverse_bind_matrices: Some(ibm),
            joints: (0..n).map(|i| json::Index::new(i as u32)).collect(),
            name: Some("Skeleton".to_owned()),
            skeleton: Some(skeleton_root),
        }],
        scenes: vec![json::Scene {
            extensions: None,
            extras: Default::default(),
            name: Some("Scene".to_owned()),
            nodes: vec![skeleton_root, mesh_node],
        }],
        scene: Some(json::Index::new(0)),
        nodes,
        ..Default::default()
    };
    Ok((root, bin.data))
}

/// `q` or `-q`, whichever has `w ≥ 0`.
fn positive_w(q: DQuat) -> DQuat {
    if q.w < 0.0 {
        -q
    } else {
        q
    }
}

/// The animation `motion`: key `k` at `k · frame_time`, a rotation channel
/// per joint with rotation channels, a translation channel per joint with
/// position channels. Input and outputs share one view.
fn animation(motion: &Motion, locals: &[LocalTransform], bin: &mut Bin) -> Result<json::Animation> {
    let joints = &motion.skeleton.joints;
    let n = joints.len();
    let frames = motion.frames();
    let times: Vec<f32> = (0..frames)
        .map(|k| (k as f64 * motion.frame_time) as f32)
        .collect();
    if let Some(k) = (1..frames).find(|&k| times[k] <= times[k - 1]) {
        return Err(MotionError::Frame {
            frame: k,
            message: format!(
                "time {} s is not after the previous frame's in 32-bit floats \
                 (frame time {} s is too small for {frames} frames)",
                times[k], motion.frame_time
            ),
        });
    }

    // Lay out the bytes first: times, then each channel's values.
    let mut data = f32_bytes(times.iter().copied());
    let mut tracks: Vec<(usize, json::animation::Property, usize, Type)> = Vec::new();
    for (j, joint) in joints.iter().enumerate() {
        let rotates = joint
            .channels
            .iter()
            .any(|c| matches!(c, Channel::Rotation(_)));
        let moves = joint
            .channels
            .iter()
            .any(|c| matches!(c, Channel::Position(_)));
        if rotates {
            let mut track: Vec<DQuat> = (0..frames)
                .map(|k| locals[k * n + j].rotation.normalize())
                .collect();
            track[0] = positive_w(track[0]);
            crate::rotation::make_continuous(&mut track);
            tracks.push((
                j,
                json::animation::Property::Rotation,
                data.len(),
                Type::Vec4,
            ));
            data.extend(f32_bytes(track.into_iter().flat_map(quat)));
        }
        if moves {
            tracks.push((
                j,
                json::animation::Property::Translation,
                data.len(),
                Type::Vec3,
            ));
            data.extend(f32_bytes(
                (0..frames).flat_map(|k| vec3(locals[k * n + j].translation)),
            ));
        }
    }
    let view = bin.view(&data, None, "animation")?;
    let first = times[0];
    let last = times[frames - 1];
    let input = bin.accessor(
        view,
        0,
        frames,
        ComponentType::F32,
        Type::Scalar,
        Some((vec![first], vec![last])),
        "time",
    )?;
    let mut channels = Vec::with_capacity(tracks.len());
    let mut samplers = Vec::with_capacity(tracks.len());
    for (s, (j, property, offset, type_)) in tracks.into_iter().enumerate() {
        let what = match property {
            json::animation::Property::Rotation => "rotation",
            _ => "translation",
        };
        let output = bin.accessor(
            view,
            offset,
            frames,
            ComponentType::F32,
            type_,
            None,
            &format!("{} {what}", joints[j].name),
        )?;
        samplers.push(json::animation::Sampler {
            extensions: None,
            extras: Default::default(),
            input,
            interpolation: Checked::Valid(json::animation::Interpolation::Linear),
            output,
        });
        channels.push(json::animation::Channel {
            sampler: index(s)?,
            target: json::animation::Target {
                extensions: None,
                extras: Default::default(),
                node: index(j)?,
                path: Checked::Valid(property),
            },
            extensions: None,
            extras: Default::default(),
        });
    }
    Ok(json::Animation {
        extensions: None,
        extras: Default::default(),
        channels,
        name: Some("motion".to_owned()),
        samplers,
    })
}

/// A GLB container: header, JSON chunk (space-padded), BIN chunk
/// (zero-padded).
fn glb(root: &json::Root, mut bin: Vec<u8>) -> Result<Vec<u8>> {
    let mut text = root.to_vec().map_err(json_error)?;
    while text.len() % 4 != 0 {
        text.push(b' ');
    }
    while bin.len() % 4 != 0 {
        bin.push(0);
    }
    let total = 12 + 8 + text.len() + 8 + bin.len();
    let too_big = || MotionError::invalid(format!("GLB of {total} bytes exceeds 4 GiB"));
    let total32 = u32::try_from(total).map_err(|_| too_big())?;
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&total32.to_le_bytes());
    for (chunk, kind) in [(&text, b"JSON"), (&bin, b"BIN\0")] {
        let len = u32::try_from(chunk.len()).map_err(|_| too_big())?;
        out.extend_from_slice(&len.to_le_bytes());
        out.extend_from_slice(kind);
        out.extend_from_slice(chunk);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{parse_bvh, BvhReadOptions, Unit};

    const CHAIN: &[u8] = b"HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n \
        CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n \
        JOINT Spine\n {\n  OFFSET 0 10 0\n  CHANNELS 3 Zrotation Xrotation Yrotation\n  \
        End Site\n  {\n   OFFSET 0 10 0\n  }\n }\n}\nMOTION\nFrames: 2\nFrame Time: 0.5\n\
        0 90 0 0 0 0 0 0 0\n1 91 2 30 0 0 0 45 0\n";

    fn chain() -> Motion {
        parse_bvh(
            CHAIN,
            BvhReadOptions {
                unit: Some(Unit::Cm),
            },
        )
        .unwrap()
    }

    #[test]
    fn format_from_extension() {
        assert_eq!(
            GltfFormat::from_path(Path::new("a/b.glb")),
            Some(GltfFormat::Glb)
        );
        assert_eq!(
            GltfFormat::from_path(Path::new("B.GLTF")),
            Some(GltfFormat::Gltf)
        );
        assert_eq!(GltfFormat::from_path(Path::new("b.bvh")), None);
        assert_eq!(GltfFormat::from_path(Path::new("glb")), None);
    }

    #[test]
    fn glb_chunks_are_aligned_and_sized() {
        let b = gltf_bytes(&chain(), GltfFormat::Glb).unwrap();
        let u32_at = |i: usize| u32::from_le_bytes(b[i..i + 4].try_into().unwrap()) as usize;
        assert_eq!(&b[0..4], b"glTF");
        assert_eq!(u32_at(4), 2);
        assert_eq!(u32_at(8), b.len());
        let json_len = u32_at(12);
        assert_eq!(&b[16..20], b"JSON");
        assert_eq!(json_len % 4, 0);
        let bin_at = 20 + json_len;
        assert_eq!(&b[bin_at + 4..bin_at + 8], b"BIN\0");
        assert_eq!(bin_at + 8 + u32_at(bin_at), b.len());
        let doc: serde_json::Value = serde_json::from_slice(&b[20..bin_at]).unwrap();
        let declared = doc["buffers"][0]["byteLength"].as_u64().unwrap() as usize;
        assert!(u32_at(bin_at) - declared < 4);
        assert!(doc["buffers"][0].get("uri").is_none());
        assert_eq!(doc["nodes"][1]["name"], "Spine");
        assert_eq!(doc["animations"][0]["name"], "motion");
    }

    #[test]
    fn gltf_is_self_contained_and_deterministic() {
        let m = chain();
        let a = gltf_bytes(&m, GltfFormat::Gltf).unwrap();
        assert_eq!(a, gltf_bytes(&m, GltfFormat::Gltf).unwrap());
        let doc: serde_json::Value = serde_json::from_slice(&a).unwrap();
        let uri = doc["buffers"][0]["uri"].as_str().unwrap();
        let data = uri
            .strip_prefix("data:application/octet-stream;base64,")
            .unwrap();
        let bin = base64::engine::general_purpose::STANDARD
            .decode(data)
            .unwrap();
        assert_eq!(
            bin.len() as u64,
            doc["buffers"][0]["byteLength"].as_u64().unwrap()
        );
        // The root's rest translation is frame 0's position, in metres.
        let t: [f32; 3] = serde_json::from_value(doc["nodes"][0]["translation"].clone()).unwrap();
        assert_eq!(t, [0.0, 0.9, 0.0]);
    }

    #[test]
    fn invalid_motions_are_errors_not_panics() {
        let mut m = chain();
        m.values[4] = f64::NAN;
        assert!(matches!(
            gltf_bytes(&m, GltfFormat::Glb),
            Err(MotionError::Frame { frame: 0, .. })
        ));
        // Frame times that collapse in f32.
        let mut m = chain();
        m.frame_time = 1e-300;
        let e = gltf_bytes(&m, GltfFormat::Glb).unwrap_err();
        assert!(e.to_string().contains("frame 1"), "{e}");
    }

    #[test]
    fn bones_are_closed_outward_solids() {
        let mut mesh = BoneMesh::default();
        assert!(mesh.add_bone(DVec3::ZERO, DVec3::new(0.0, 0.0, 0.3), 0));
        assert!(!mesh.add_bone(DVec3::ONE, DVec3::ONE, 0));
        assert_eq!(mesh.positions.len(), 24);
        let centre = DVec3::new(0.0, 0.0, 0.3 * BONE_WAIST);
        for (tri, n) in mesh.positions.chunks(3).zip(mesh.normals.chunks(3)) {
            let v: Vec<DVec3> = tri
                .iter()
                .map(|p| DVec3::from_array(p.map(f64::from)))
                .collect();
            let face = (v[1] - v[0]).cross(v[2] - v[0]).normalize();
            let n = DVec3::from_array(n[0].map(f64::from));
            // Counter-clockwise seen from outside, and the normal agrees.
            assert!(face.dot(n) > 0.999);
            assert!(n.dot(v[0] - centre) > 0.0);
        }
    }
}
