//! Lifting a joint onto its viewing ray at a bone's length from a known
//! neighbour (book §2.1.3.2, eq. 2-22; spec 02 §3.10).

use glam::DVec3;

/// How the viewing ray meets the sphere round the known neighbour.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Roots {
    /// Two points: `near` is the nearer to the optical centre.
    Two {
        /// The root `Z−` (nearer the camera).
        near: DVec3,
        /// The root `Z+`.
        far: DVec3,
    },
    /// The ray touches the sphere (`|Z+ − Z−| < tangent_tol·Len`): one point.
    Tangent(DVec3),
    /// The ray misses the sphere: the point of the ray nearest the
    /// neighbour, which lies `distance_m` from it (more than the bone).
    Miss {
        /// The foot of the perpendicular from the neighbour to the ray.
        point: DVec3,
        /// Its distance from the neighbour, metres.
        distance_m: f64,
    },
}

impl Roots {
    /// How many roots the case has (0, 1 or 2), as the decision log counts.
    pub fn count(&self) -> u8 {
        match self {
            Roots::Two { .. } => 2,
            Roots::Tangent(_) => 1,
            Roots::Miss { .. } => 0,
        }
    }

    /// The two candidates, equal when there is one (tangent or miss).
    pub fn candidates(&self) -> [DVec3; 2] {
        match *self {
            Roots::Two { near, far } => [near, far],
            Roots::Tangent(p) | Roots::Miss { point: p, .. } => [p, p],
        }
    }
}

/// Where the ray `Z·r` (camera frame, `r = (u/f, v/f, 1)`) meets the sphere
/// of radius `len` round `known`: eq. 2-22,
/// `(r·r)Z² − 2(r·P′)Z + (P′·P′ − Len²) = 0`, with Vieta's product for the
/// smaller root so that it stays accurate when the roots are far apart.
/// `tangent_tol` is the spec's `1e-3` (relative to `len`).
pub fn ray_sphere(ray: DVec3, known: DVec3, len: f64, tangent_tol: f64) -> Roots {
    let rr = ray.length_squared();
    let rp = ray.dot(known);
    let c = known.length_squared() - len * len;
    let disc = rp * rp - rr * c;
    let foot = ray * (rp / rr);
    if disc < 0.0 {
        return Roots::Miss {
            point: foot,
            distance_m: (known - foot).length(),
        };
    }
    let s = disc.sqrt();
    // |Z+ − Z−|·|r| = 2√Δ/√(r·r) is the distance between the two points.
    if 2.0 * s / rr.sqrt() < tangent_tol * len {
        return Roots::Tangent(foot);
    }
    let z_far = (rp + s) / rr;
    let z_near = if z_far.abs() > 0.0 {
        c / (rr * z_far)
    } else {
        (rp - s) / rr
    };
    Roots::Two {
        near: ray * z_near,
        far: ray * z_far,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A small deterministic generator for test data.
    fn lcg(state: &mut u64) -> f64 {
        *state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (*state >> 11) as f64 / (1u64 << 53) as f64
    }

    #[test]
    fn u_rs_1_roots_lie_on_the_sphere_and_cases_are_classified() {
        // Spec 02 §6.3 U-RS-1: random neighbours, lengths and rays.
        let mut s = 7u64;
        let (mut two, mut miss) = (0, 0);
        for _ in 0..2000 {
            let known = DVec3::new(
                lcg(&mut s) * 2.0 - 1.0,
                lcg(&mut s) * 2.0 - 1.0,
                2.0 + 4.0 * lcg(&mut s),
            );
            let len = 0.05 + 0.5 * lcg(&mut s);
            // Rays round the neighbour's direction, some missing the sphere.
            let dir = known / known.z + DVec3::new(lcg(&mut s) - 0.5, lcg(&mut s) - 0.5, 0.0) * 0.3;
            let ray = DVec3::new(dir.x, dir.y, 1.0);
            let foot_dist = (known - ray * (ray.dot(known) / ray.length_squared())).length();
            match ray_sphere(ray, known, len, 1e-3) {
                Roots::Two { near, far } => {
                    two += 1;
                    assert!(foot_dist < len);
                    for p in [near, far] {
                        assert!(((p - known).length() - len).abs() < 1e-9, "{p}");
                        // On the ray: parallel to r.
                        assert!(p.cross(ray).length() < 1e-9 * p.length());
                    }
                    assert!(near.length() < far.length());
                }
                Roots::Miss { distance_m, .. } => {
                    miss += 1;
                    assert!(foot_dist > len && (distance_m - foot_dist).abs() < 1e-12);
                }
                Roots::Tangent(_) => assert!((foot_dist - len).abs() < 1e-3 * len),
            }
        }
        assert!(
            two > 200 && miss > 200,
            "{two} two-root, {miss} missing cases"
        );
        // The tangent case, exactly: a ray at distance len from the centre.
        let known = DVec3::new(0.3, 0.0, 4.0);
        match ray_sphere(DVec3::new(0.0, 0.0, 1.0), known, 0.3, 1e-3) {
            Roots::Tangent(p) => assert!((p - DVec3::new(0.0, 0.0, 4.0)).length() < 1e-12),
            other => panic!("expected a tangent, found {other:?}"),
        }
    }
}
