//! glTF export of real BVH files, read back with the `gltf` crate and checked
//! against our own forward kinematics; and, when `node` and
//! `tools/node_modules/gltf-validator` are installed (`cd tools && npm
//! install`), validated by the Khronos glTF validator.

use glam::{DMat4, DQuat, DVec3};
use std::path::{Path, PathBuf};
use std::process::Command;
use vbhas_motion::{
    fk_all, gltf_bytes, read_bvh, BvhReadOptions, Channel, GltfFormat, Motion, WorldTransform,
};

fn repo(rel: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(rel)
}

fn walk01() -> Motion {
    read_bvh(
        &repo("fixtures/fk-oracle/walk01.bvh"),
        BvhReadOptions::default(),
    )
    .unwrap()
}

fn cmu01_01() -> Motion {
    let m = read_bvh(
        &repo("fixtures/cmu-misc/01_01.bvh"),
        BvhReadOptions::default(),
    )
    .unwrap();
    m.slice(0, 200).unwrap()
}

/// Writes `bytes` under the test's scratch folder and returns the path.
fn write(name: &str, bytes: &[u8]) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("gltf-export");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(name);
    std::fs::write(&path, bytes).unwrap();
    path
}

/// The validator script, when node and the npm package are installed.
fn validator() -> Option<PathBuf> {
    let script = repo("tools/validate-gltf.mjs");
    let package = repo("tools/node_modules/gltf-validator");
    let node = Command::new("node").arg("--version").output();
    (package.is_dir() && node.is_ok_and(|o| o.status.success())).then_some(script)
}

/// Runs the Khronos validator on `path` (when installed) and asserts no
/// errors; returns the warning count, or `None` when the check was skipped.
fn validate(path: &Path) -> Option<u64> {
    let Some(script) = validator() else {
        eprintln!(
            "glTF validator check SKIPPED for {}: needs `node` and `cd tools && npm install`",
            path.display()
        );
        return None;
    };
    let out = Command::new("node")
        .arg(&script)
        .arg(path)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let report: serde_json::Value = serde_json::from_str(&stdout).unwrap_or_else(|e| {
        panic!(
            "validator printed no JSON ({e}): {stdout}\n{}",
            String::from_utf8_lossy(&out.stderr)
        )
    });
    let errors = report["errors"].as_u64().unwrap();
    let warnings = report["warnings"].as_u64().unwrap();
    eprintln!(
        "validator on {}: {errors} errors, {warnings} warnings, {} infos, {} hints, codes {}",
        path.display(),
        report["infos"],
        report["hints"],
        report["codes"]
    );
    assert_eq!(errors, 0, "validator errors: {report:#}");
    assert!(out.status.success(), "validator exited with {}", out.status);
    Some(warnings)
}

/// A node's local transform, as a glTF viewer composes it (T · R · S).
fn local_matrix(t: [f32; 3], r: [f32; 4], s: [f32; 3]) -> DMat4 {
    let t = DVec3::new(t[0].into(), t[1].into(), t[2].into());
    let r = DQuat::from_xyzw(r[0].into(), r[1].into(), r[2].into(), r[3].into());
    let s = DVec3::new(s[0].into(), s[1].into(), s[2].into());
    DMat4::from_scale_rotation_translation(s, r, t)
}

fn v3(v: [f32; 3]) -> DVec3 {
    DVec3::new(v[0].into(), v[1].into(), v[2].into())
}

fn distance_to_segment(p: DVec3, a: DVec3, b: DVec3) -> f64 {
    let ab = b - a;
    let t = if ab.length_squared() > 0.0 {
        ((p - a).dot(ab) / ab.length_squared()).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (a + ab * t - p).length()
}

/// What one exported file holds, read back through the `gltf` crate.
struct Exported {
    doc: gltf::Document,
    buffers: Vec<gltf::buffer::Data>,
}

impl Exported {
    fn read(bytes: &[u8]) -> Self {
        let (doc, buffers, images) = gltf::import_slice(bytes).unwrap();
        assert!(images.is_empty());
        Exported { doc, buffers }
    }

    /// Per node, its animated local matrix at key `k` (rest transform where
    /// no channel targets it), composed down the node tree into world space.
    fn world_at_key(&self, k: usize) -> Vec<DMat4> {
        let nodes: Vec<gltf::Node> = self.doc.nodes().collect();
        let mut trs: Vec<([f32; 3], [f32; 4], [f32; 3])> =
            nodes.iter().map(|n| n.transform().decomposed()).collect();
        if let Some(anim) = self.doc.animations().next() {
            for ch in anim.channels() {
                let reader = ch.reader(|b| Some(&self.buffers[b.index()]));
                let node = ch.target().node().index();
                match reader.read_outputs().unwrap() {
                    gltf::animation::util::ReadOutputs::Rotations(r) => {
                        trs[node].1 = r.into_f32().nth(k).unwrap();
                    }
                    gltf::animation::util::ReadOutputs::Translations(t) => {
                        trs[node].0 = t.into_iter().nth(k).unwrap();
                    }
                    other => panic!("unexpected channel {:?}", std::mem::discriminant(&other)),
                }
            }
        }
        let mut world = vec![None; nodes.len()];
        fn walk(
            node: &gltf::Node,
            parent: DMat4,
            trs: &[([f32; 3], [f32; 4], [f32; 3])],
            world: &mut [Option<DMat4>],
        ) {
            let (t, r, s) = trs[node.index()];
            let m = parent * local_matrix(t, r, s);
            assert!(world[node.index()].is_none(), "node visited twice");
            world[node.index()] = Some(m);
            for c in node.children() {
                walk(&c, m, trs, world);
            }
        }
        for root in self.doc.default_scene().unwrap().nodes() {
            walk(&root, DMat4::IDENTITY, &trs, &mut world);
        }
        world
            .into_iter()
            .map(|m| m.expect("node not in scene"))
            .collect()
    }
}

/// Exports `motion` in both formats, validates them, reads them back and
/// checks structure, timing and world joint positions against `fk_all`.
/// Returns the validator's warning counts (when it ran).
fn check(name: &str, motion: &Motion, samplers: usize) -> Vec<u64> {
    let mut warnings = Vec::new();
    for format in [GltfFormat::Glb, GltfFormat::Gltf] {
        let ext = if format == GltfFormat::Glb {
            "glb"
        } else {
            "gltf"
        };
        let bytes = gltf_bytes(motion, format).unwrap();
        let path = write(&format!("{name}.{ext}"), &bytes);
        assert_eq!(GltfFormat::from_path(&path), Some(format));
        if format == GltfFormat::Glb {
            assert_eq!(&bytes[..4], b"glTF");
            assert_eq!(bytes.len() % 4, 0);
        } else {
            let text = std::str::from_utf8(&bytes).unwrap();
            assert!(text.contains("\"uri\": \"data:application/octet-stream;base64,"));
        }
        warnings.extend(validate(&path));
        check_content(motion, &Exported::read(&bytes), samplers);
    }
    warnings
}

fn check_content(motion: &Motion, ex: &Exported, samplers: usize) {
    let skel = &motion.skeleton;
    let n = skel.joints.len();
    let frames = motion.frames();
    let doc = &ex.doc;
    let json = doc.as_json();

    // Nodes: the skeleton's, same names and tree, then the mesh node.
    assert_eq!(doc.nodes().count(), n + 1);
    for (i, j) in skel.joints.iter().enumerate() {
        let node = doc.nodes().nth(i).unwrap();
        assert_eq!(node.name(), Some(j.name.as_str()));
        let children: Vec<usize> = node.children().map(|c| c.index()).collect();
        assert_eq!(children, skel.children(i).collect::<Vec<_>>());
    }
    let mesh_node = doc.nodes().nth(n).unwrap();
    let raw = &json.nodes[n];
    assert!(raw.translation.is_none() && raw.rotation.is_none() && raw.scale.is_none());
    assert!(raw.matrix.is_none());
    let skin = mesh_node.skin().expect("mesh node has the skin");
    assert!(mesh_node.mesh().is_some());
    let scene_roots: Vec<usize> = doc
        .default_scene()
        .unwrap()
        .nodes()
        .map(|n| n.index())
        .collect();
    assert_eq!(scene_roots, vec![0, n]);

    // Skin: every skeleton node a joint, in order, rooted at the root, and
    // bound in the rest pose.
    let joint_nodes: Vec<usize> = skin.joints().map(|j| j.index()).collect();
    assert_eq!(joint_nodes, (0..n).collect::<Vec<_>>());
    assert_eq!(skin.skeleton().map(|s| s.index()), Some(0));
    let ibm: Vec<DMat4> = skin
        .reader(|b| Some(&ex.buffers[b.index()]))
        .read_inverse_bind_matrices()
        .unwrap()
        .map(|m| DMat4::from_cols_array_2d(&m.map(|c| c.map(f64::from))))
        .collect();
    assert_eq!(ibm.len(), n);
    let rest: Vec<DVec3> = skel
        .rest_positions()
        .into_iter()
        .map(|p| p * skel.unit.metres())
        .collect();
    for (m, p) in ibm.iter().zip(&rest) {
        assert!(
            m.transform_point3(*p).length() < 1e-5,
            "IBM is not the rest pose's inverse"
        );
    }

    // Buffer views: 4-byte aligned; targets on vertex and index data only.
    for v in doc.views() {
        assert_eq!(v.offset() % 4, 0, "view {} misaligned", v.index());
        let name = v.name().unwrap();
        let vertex_or_index =
            ["positions", "normals", "joints", "weights", "indices"].contains(&name);
        assert_eq!(v.target().is_some(), vertex_or_index, "view {name}");
    }
    assert_eq!(doc.buffers().count(), 1);

    // Mesh: unit normals, rigid binding to a real joint, positions in bounds.
    let prim = doc.meshes().next().unwrap().primitives().next().unwrap();
    assert!(prim.material().index().is_some());
    let reader = prim.reader(|b| Some(&ex.buffers[b.index()]));
    let positions: Vec<[f32; 3]> = reader.read_positions().unwrap().collect();
    let normals: Vec<[f32; 3]> = reader.read_normals().unwrap().collect();
    let joints: Vec<[u16; 4]> = reader.read_joints(0).unwrap().into_u16().collect();
    let weights: Vec<[f32; 4]> = reader.read_weights(0).unwrap().into_f32().collect();
    let indices: Vec<u32> = reader.read_indices().unwrap().into_u32().collect();
    assert!(!positions.is_empty() && positions.len() % 3 == 0);
    assert_eq!(indices.len() % 3, 0);
    assert!(indices.iter().all(|&i| (i as usize) < positions.len()));
    assert_eq!(normals.len(), positions.len());
    for nv in &normals {
        let l = v3(*nv).length();
        assert!(l.is_finite() && (l - 1.0).abs() < 1e-5, "normal {nv:?}");
    }
    for (j, w) in joints.iter().zip(&weights) {
        assert!((w.iter().sum::<f32>() - 1.0).abs() < 1e-6);
        assert_eq!(w[0], 1.0);
        assert!(usize::from(j[0]) < n && !skel.joints[usize::from(j[0])].end_site);
    }
    // POSITION's min / max are the exact bounds of the data.
    let bb = prim.bounding_box();
    let bound = |pick: fn(f32, f32) -> f32, start: f32| {
        positions
            .iter()
            .fold([start; 3], |a, p| std::array::from_fn(|c| pick(a[c], p[c])))
    };
    let (lo, hi) = (
        bound(f32::min, f32::INFINITY),
        bound(f32::max, f32::NEG_INFINITY),
    );
    assert_eq!((bb.min, bb.max), (lo, hi));

    // Animation: one, `motion`, keys at k · frame_time.
    let world_fk = fk_all(motion);
    let anims: Vec<gltf::Animation> = doc.animations().collect();
    if frames == 0 {
        assert!(anims.is_empty());
    } else {
        assert_eq!(anims.len(), 1);
        let anim = &anims[0];
        assert_eq!(anim.name(), Some("motion"));
        assert_eq!(anim.samplers().count(), samplers);
        assert_eq!(anim.channels().count(), samplers);
        for ch in anim.channels() {
            let s = ch.sampler();
            assert_eq!(s.interpolation(), gltf::animation::Interpolation::Linear);
            assert_eq!(s.input().count(), frames);
            assert_eq!(s.output().count(), frames);
            let node = ch.target().node().index();
            let joint = &skel.joints[node];
            let reader = ch.reader(|b| Some(&ex.buffers[b.index()]));
            let times: Vec<f32> = reader.read_inputs().unwrap().collect();
            for (k, t) in times.iter().enumerate() {
                let want = k as f64 * motion.frame_time;
                assert!(
                    (f64::from(*t) - want).abs() <= 1e-6 * want.max(1.0),
                    "time {k}"
                );
            }
            assert!(times.windows(2).all(|w| w[1] > w[0]));
            let input = s.input();
            assert_eq!(input.min().unwrap()[0].as_f64(), Some(f64::from(times[0])));
            assert_eq!(
                input.max().unwrap()[0].as_f64(),
                Some(f64::from(times[frames - 1]))
            );
            match reader.read_outputs().unwrap() {
                gltf::animation::util::ReadOutputs::Rotations(r) => {
                    assert!(joint
                        .channels
                        .iter()
                        .any(|c| matches!(c, Channel::Rotation(_))));
                    let q: Vec<DQuat> = r
                        .into_f32()
                        .map(|q| DQuat::from_array(q.map(f64::from)))
                        .collect();
                    for (k, qk) in q.iter().enumerate() {
                        assert!((qk.length() - 1.0).abs() < 1e-6, "unnormalised key {k}");
                        // Same rotation as the motion's own.
                        let want = motion.local_transforms(k).unwrap()[node].rotation;
                        assert!(qk.dot(want).abs() > 1.0 - 1e-6, "key {k} of {}", joint.name);
                    }
                    assert!(q.windows(2).all(|w| w[0].dot(w[1]) >= 0.0), "sign flip");
                }
                gltf::animation::util::ReadOutputs::Translations(_) => {
                    assert!(joint
                        .channels
                        .iter()
                        .any(|c| matches!(c, Channel::Position(_))));
                }
                _ => panic!("only rotation and translation channels expected"),
            }
        }
    }

    // World positions of every node, from the glTF hierarchy and its
    // animation values, equal FK's (to 1e-5 m) at a few frames; and the
    // skinned mesh follows: each vertex lies within its bone's radius of the
    // segment from its joint to a child.
    let keys: Vec<usize> = if frames == 0 {
        vec![0]
    } else {
        let mut k = vec![0, 1.min(frames - 1), frames / 2, frames - 1];
        k.dedup();
        k
    };
    let mut worst = 0.0f64;
    for &k in &keys {
        let world = ex.world_at_key(k);
        let fk: Vec<WorldTransform> = if frames == 0 {
            rest.iter()
                .map(|&p| WorldTransform {
                    position: p,
                    rotation: DQuat::IDENTITY,
                })
                .collect()
        } else {
            world_fk[k * n..(k + 1) * n].to_vec()
        };
        for (i, w) in fk.iter().enumerate() {
            let ours = world[i].transform_point3(DVec3::ZERO);
            worst = worst.max((ours - w.position).length());
        }
        for (p, j) in positions.iter().zip(&joints) {
            let parent = usize::from(j[0]);
            let skinned = (world[parent] * ibm[parent]).transform_point3(v3(*p));
            let near = skel
                .children(parent)
                .map(|c| {
                    let len = (rest[c] - rest[parent]).length();
                    distance_to_segment(skinned, fk[parent].position, fk[c].position) - 0.1 * len
                })
                .fold(f64::INFINITY, f64::min);
            assert!(near < 1e-5, "vertex off its bone by {near} m at frame {k}");
        }
    }
    assert!(
        worst < 1e-5,
        "glTF world positions differ from FK by {worst} m"
    );
    eprintln!("world positions vs fk_all: largest difference {worst:.2e} m");
}

#[test]
fn walk01_exports_valid_gltf_matching_fk() {
    let m = walk01();
    assert_eq!(m.skeleton.joints.len(), 24);
    // 19 joints with rotations, and the root's translation.
    let warnings = check("walk01", &m, 20);
    assert!(warnings.iter().all(|&w| w == 0), "warnings: {warnings:?}");
}

#[test]
fn cmu_01_01_exports_valid_gltf_matching_fk() {
    let m = cmu01_01();
    assert_eq!(m.frames(), 200);
    assert_eq!(m.skeleton.joints.len(), 38);
    // CMU's zero-length hip and thumb bones must not break the mesh.
    let warnings = check("cmu_01_01", &m, 32);
    assert!(warnings.iter().all(|&w| w == 0), "warnings: {warnings:?}");
}

#[test]
fn single_frame_motion_has_a_one_key_animation() {
    let m = walk01().slice(40, 41).unwrap();
    check("walk01_single", &m, 20);
}

#[test]
fn motion_without_frames_exports_the_rest_pose() {
    let mut m = walk01();
    m.values.clear();
    assert_eq!(m.frames(), 0);
    check("walk01_rest", &m, 0);
}

/// Exports `motion` as GLB, validates it and compares world positions of the
/// skeleton's nodes with `fk_all` at every frame.
fn export_and_compare(name: &str, motion: &Motion) -> Exported {
    let bytes = gltf_bytes(motion, GltfFormat::Glb).unwrap();
    validate(&write(&format!("{name}.glb"), &bytes));
    let ex = Exported::read(&bytes);
    let n = motion.skeleton.joints.len();
    let fk = fk_all(motion);
    for k in 0..motion.frames() {
        let world = ex.world_at_key(k);
        for i in 0..n {
            let d = world[i].transform_point3(DVec3::ZERO) - fk[k * n + i].position;
            assert!(d.length() < 1e-5, "node {i} frame {k} off by {d}");
        }
    }
    ex
}

#[test]
fn several_roots_get_a_common_skeleton_node() {
    let bvh = b"HIERARCHY
ROOT A
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  End Site
  {
    OFFSET 0 50 0
  }
}
ROOT B
{
  OFFSET 100 0 0
  CHANNELS 3 Yrotation Xrotation Zrotation
  JOINT B1
  {
    OFFSET 0 0 40
    CHANNELS 3 Xposition Yposition Zposition
    End Site
    {
      OFFSET 10 0 0
    }
  }
}
MOTION
Frames: 3
Frame Time: 0.1
0 0 0 0 0 0 10 20 30 0 0 40
5 1 -2 90 30 10 -170 20 30 1 2 40
10 2 -4 180 60 20 170 -20 30 2 4 44
";
    let m = vbhas_motion::parse_bvh(
        bvh,
        BvhReadOptions {
            unit: Some(vbhas_motion::Unit::Cm),
        },
    )
    .unwrap();
    let n = m.skeleton.joints.len();
    assert_eq!(n, 5);
    let ex = export_and_compare("two_roots", &m);
    assert_eq!(ex.doc.nodes().count(), n + 2);
    let group = ex.doc.nodes().nth(n + 1).unwrap();
    assert_eq!(group.name(), Some("Skeleton"));
    let children: Vec<usize> = group.children().map(|c| c.index()).collect();
    assert_eq!(children, vec![0, 2]);
    let skin = ex.doc.skins().next().unwrap();
    assert_eq!(skin.skeleton().map(|s| s.index()), Some(n + 1));
    let roots: Vec<usize> = ex
        .doc
        .default_scene()
        .unwrap()
        .nodes()
        .map(|x| x.index())
        .collect();
    assert_eq!(roots, vec![n + 1, n]);
    // Rotations of A and B, translations of A and B1.
    let anim = ex.doc.animations().next().unwrap();
    let mut targets: Vec<(usize, String)> = anim
        .channels()
        .map(|c| {
            (
                c.target().node().index(),
                format!("{:?}", c.target().property()),
            )
        })
        .collect();
    targets.sort();
    assert_eq!(
        targets,
        [
            (0, "Rotation"),
            (0, "Translation"),
            (2, "Rotation"),
            (3, "Translation")
        ]
        .map(|(i, p)| (i, p.to_owned()))
    );
}

#[test]
fn zero_length_bones_make_no_nan_and_never_an_empty_mesh() {
    // Every offset zero: no bone is long enough for geometry.
    let bvh = b"HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 3 Zrotation Xrotation Yrotation
  JOINT Spine
  {
    OFFSET 0 0 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 0 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.5
0 0 0 0 0 0
10 20 30 40 50 60
";
    let m = vbhas_motion::parse_bvh(
        bvh,
        BvhReadOptions {
            unit: Some(vbhas_motion::Unit::M),
        },
    )
    .unwrap();
    let ex = export_and_compare("degenerate", &m);
    let prim = ex.doc.meshes().next().unwrap().primitives().next().unwrap();
    let reader = prim.reader(|b| Some(&ex.buffers[b.index()]));
    let normals: Vec<[f32; 3]> = reader.read_normals().unwrap().collect();
    // The fallback: an octahedron around the root, 8 flat triangles.
    assert_eq!(normals.len(), 24);
    assert!(normals.iter().all(|v| (v3(*v).length() - 1.0).abs() < 1e-6));
    let joints: Vec<[u16; 4]> = reader.read_joints(0).unwrap().into_u16().collect();
    assert!(joints.iter().all(|j| j[0] == 0));
}
