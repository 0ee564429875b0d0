//! The `camera` document (DESIGN §4; `docs/formats.md`): `K`, distortion,
//! world→camera `R, t` (metres), image size, and optional calibration
//! diagnostics.

use super::{Camera, Distortion, Intrinsics, Pose};
use crate::{MotionError, Result};
use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

/// The document kind.
pub const CAMERA_KIND: &str = "camera";
/// The document version.
pub const CAMERA_VERSION: u32 = 1;

/// One calibration view's pose and error, as stored in the document.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ViewReport {
    /// RMS reprojection error of this view, px.
    pub rms_px: f64,
    /// Number of points in the view.
    pub points: usize,
    /// Target→camera rotation, row-major.
    #[serde(rename = "R")]
    pub r: [[f64; 3]; 3],
    /// Target→camera translation, metres.
    pub t: [f64; 3],
}

/// The serde body of a `camera` document.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(from = "CameraDocumentIn")]
pub struct CameraDocument {
    /// Image `[width, height]` in pixels, when known.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub image_size: Option<[u32; 2]>,
    /// `K = [[fx, skew, cx], [0, fy, cy], [0, 0, 1]]`, pixels, row-major.
    pub k: [[f64; 3]; 3],
    /// `[k1, k2, p1, p2, k3]` (OpenCV's order and model).
    pub dist: [f64; 5],
    /// World→camera rotation, row-major.
    #[serde(rename = "R")]
    pub r: [[f64; 3]; 3],
    /// World→camera translation, metres.
    pub t: [f64; 3],
    /// RMS reprojection error of the calibration, px.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rms_px: Option<f64>,
    /// Per-view diagnostics of the calibration.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub views: Vec<ViewReport>,
}

/// What [`CameraDocument`] reads: its fields plus the header, which
/// [`CameraDocument::from_json`] has checked already, so that
/// `deny_unknown_fields` still catches a misspelt field.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CameraDocumentIn {
    #[serde(default, rename = "vbhas")]
    _kind: Option<serde::de::IgnoredAny>,
    #[serde(default, rename = "version")]
    _version: Option<serde::de::IgnoredAny>,
    #[serde(default)]
    image_size: Option<[u32; 2]>,
    k: [[f64; 3]; 3],
    dist: [f64; 5],
    #[serde(rename = "R")]
    r: [[f64; 3]; 3],
    t: [f64; 3],
    #[serde(default)]
    rms_px: Option<f64>,
    #[serde(default)]
    views: Vec<ViewReport>,
}

impl From<CameraDocumentIn> for CameraDocument {
    fn from(d: CameraDocumentIn) -> Self {
        CameraDocument {
            image_size: d.image_size,
            k: d.k,
            dist: d.dist,
            r: d.r,
            t: d.t,
            rms_px: d.rms_px,
            views: d.views,
        }
    }
}

fn rows(m: &Matrix3<f64>) -> [[f64; 3]; 3] {
    [0, 1, 2].map(|r| [0, 1, 2].map(|c| m[(r, c)]))
}

fn matrix(a: &[[f64; 3]; 3]) -> Matrix3<f64> {
    Matrix3::from_fn(|r, c| a[r][c])
}

impl CameraDocument {
    /// The document of `camera`, whose translation is in metres.
    pub fn from_camera(camera: &Camera, image_size: Option<[u32; 2]>) -> CameraDocument {
        CameraDocument {
            image_size,
            k: rows(&camera.intrinsics.k()),
            dist: camera.distortion.to_array(),
            r: rows(&camera.pose.rotation()),
            t: camera.pose.t.into(),
            rms_px: None,
            views: Vec::new(),
        }
    }

    /// The camera this document describes (translation in metres).
    ///
    /// # Errors
    /// [`MotionError::Invalid`] when `K` is malformed, `R` is not a rotation
    /// (orthonormal to 1e-6, determinant +1) or a number is not finite.
    pub fn camera(&self) -> Result<Camera> {
        let intrinsics = Intrinsics::from_k(&matrix(&self.k))?;
        let r = matrix(&self.r);
        if r.iter()
            .chain(&self.t)
            .chain(&self.dist)
            .any(|v| !v.is_finite())
        {
            return Err(MotionError::invalid("camera: R, t and dist must be finite"));
        }
        if (r.transpose() * r - Matrix3::identity()).amax() > 1e-6 || r.determinant() < 0.0 {
            return Err(MotionError::invalid(
                "camera: R is not a rotation (orthonormal with determinant +1)",
            ));
        }
        Ok(Camera {
            intrinsics,
            distortion: Distortion::from_array(self.dist),
            pose: Pose::from_rotation(&r, Vector3::from(self.t)),
        })
    }

    /// The document as JSON, header first.
    pub fn to_json(&self) -> Result<String> {
        crate::write_document(self, CAMERA_KIND, CAMERA_VERSION)
    }

    /// Parses and checks a `camera` document.
    ///
    /// # Errors
    /// The header and syntax errors of [`crate::read_document`], and
    /// those of [`CameraDocument::camera`].
    pub fn from_json(text: &[u8]) -> Result<CameraDocument> {
        let doc: CameraDocument = crate::read_document(text, CAMERA_KIND, CAMERA_VERSION)?;
        doc.camera()?;
        Ok(doc)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn camera_document_round_trips() {
        let cam = Camera {
            intrinsics: Intrinsics {
                fx: 832.5,
                fy: 832.53,
                cx: 303.959,
                cy: 206.585,
                skew: 0.204494,
            },
            distortion: Distortion {
                k1: -0.228601,
                k2: 0.190353,
                ..Distortion::NONE
            },
            pose: Pose {
                rvec: Vector3::new(0.1, -0.2, 0.05),
                t: Vector3::new(-0.1, 0.09, 0.32),
            },
        };
        let mut doc = CameraDocument::from_camera(&cam, Some([640, 480]));
        doc.rms_px = Some(0.335);
        let json = doc.to_json().unwrap();
        assert!(json.starts_with("{\n  \"vbhas\": \"camera\",\n  \"version\": 1,"));
        let back = CameraDocument::from_json(json.as_bytes()).unwrap();
        assert_eq!(back, doc);
        let c = back.camera().unwrap();
        assert_eq!(c.intrinsics, cam.intrinsics);
        assert!((c.pose.rvec - cam.pose.rvec).norm() < 1e-12);
    }

    #[test]
    fn camera_document_refuses_bad_content() {
        let good = CameraDocument::from_camera(
            &Camera {
                intrinsics: Intrinsics {
                    fx: 500.0,
                    fy: 500.0,
                    cx: 320.0,
                    cy: 240.0,
                    skew: 0.0,
                },
                distortion: Distortion::NONE,
                pose: Pose::identity(),
            },
            None,
        );
        let mut bad_r = good.clone();
        bad_r.r[0][0] = 2.0;
        let e = CameraDocument::from_json(bad_r.to_json().unwrap().as_bytes()).unwrap_err();
        assert!(e.to_string().contains("not a rotation"), "{e}");
        let text = good
            .to_json()
            .unwrap()
            .replace("\"dist\"", "\"distortion\"");
        assert!(CameraDocument::from_json(text.as_bytes()).is_err());
        let text = good.to_json().unwrap().replace("\"camera\"", "\"rig\"");
        let e = CameraDocument::from_json(text.as_bytes()).unwrap_err();
        assert!(e.to_string().contains("expected camera v1"), "{e}");
    }
}
