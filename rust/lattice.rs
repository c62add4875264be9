//! Plate geometry and the influence matrix of the no-penetration and Kelvin conditions.
//!
//! Each harvester is a rigid flat plate of N equal elements. Element j has its vortex point (VP) at
//! 1/4 and its control point (CP) at 3/4 of its length. A point at chordwise offset s from the
//! reference point (s > 0 aft) sits at r = (x_ref, y_ref − h) + s t̂ with t̂ = (cos θ, −sin θ), and the
//! upward normal is n̂ = (sin θ, cos θ) (MODEL.md, "Conventions").

use crate::kernel::INV_TWO_PI;

/// The pose of one plate: plunge h (m, positive down), pitch θ (rad, nose-up) and their rates.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Pose {
    pub h: f64,
    pub theta: f64,
    pub hdot: f64,
    pub thetadot: f64,
}

/// A rigid flat plate discretised into `n` equal elements, in its body frame.
#[derive(Clone, Debug)]
pub struct Plate {
    /// Number of elements N.
    pub n: usize,
    /// Element length Δx = c/N (m).
    pub dx: f64,
    /// Chordwise offsets of the vortex points from the reference point (m, aft positive).
    pub s_vp: Vec<f64>,
    /// Chordwise offsets of the control points from the reference point (m, aft positive).
    pub s_cp: Vec<f64>,
    /// Offset of the leading edge (m, negative) and of the trailing edge (m).
    pub s_le: f64,
    pub s_te: f64,
    /// Reference point at rest (m).
    pub x_ref: f64,
    pub y_ref: f64,
}

impl Plate {
    /// Plate of semichord `b` (m) whose reference point sits b(1 + a) aft of the leading edge.
    pub fn new(b: f64, a: f64, n: usize, x_ref: f64, y_ref: f64) -> Self {
        let c = 2.0 * b;
        let dx = c / n as f64;
        let s_le = -b * (1.0 + a);
        let s_vp = (0..n).map(|j| s_le + (j as f64 + 0.25) * dx).collect();
        let s_cp = (0..n).map(|j| s_le + (j as f64 + 0.75) * dx).collect();
        Plate {
            n,
            dx,
            s_vp,
            s_cp,
            s_le,
            s_te: s_le + c,
            x_ref,
            y_ref,
        }
    }

    /// The body frame of the plate at `pose`.
    pub fn frame(&self, pose: &Pose) -> Frame {
        let (sn, cs) = pose.theta.sin_cos();
        Frame {
            ox: self.x_ref,
            oy: self.y_ref - pose.h,
            tx: cs,
            ty: -sn,
            nx: sn,
            ny: cs,
            hdot: pose.hdot,
            thetadot: pose.thetadot,
        }
    }

    /// Normal-velocity influence of the plate's own vortex points on its control points:
    /// D[j][k] = K(CP_j − VP_k)·n̂. It depends on the chordwise offsets only (the plate is rigid), so it
    /// is computed once and cached. Row-major N×N.
    pub fn self_influence(&self, delta: f64) -> Vec<f64> {
        let n = self.n;
        let d2 = delta * delta;
        let mut m = vec![0.0; n * n];
        for j in 0..n {
            for k in 0..n {
                // CP_j − VP_k = d t̂, and K(d t̂)·n̂ = −d / (2π (d² + δ²)).
                let d = self.s_cp[j] - self.s_vp[k];
                m[j * n + k] = -d * INV_TWO_PI / (d * d + d2);
            }
        }
        m
    }
}

/// Position and rigid-body velocity field of a plate at one instant.
#[derive(Clone, Copy, Debug)]
pub struct Frame {
    pub ox: f64,
    pub oy: f64,
    pub tx: f64,
    pub ty: f64,
    pub nx: f64,
    pub ny: f64,
    pub hdot: f64,
    pub thetadot: f64,
}

impl Frame {
    #[inline]
    pub fn point(&self, s: f64) -> (f64, f64) {
        (self.ox + s * self.tx, self.oy + s * self.ty)
    }

    /// Velocity of the plate point at offset s: (−s θ̇ sin θ, −ḣ − s θ̇ cos θ).
    #[inline]
    pub fn velocity(&self, s: f64) -> (f64, f64) {
        (
            -s * self.thetadot * self.nx,
            -self.hdot - s * self.thetadot * self.ny,
        )
    }
}

/// Normal-velocity influence of a unit vortex at (sx, sy) on a point (x, y) with normal (nx, ny).
#[inline]
pub fn normal_influence(x: f64, y: f64, nx: f64, ny: f64, sx: f64, sy: f64, delta2: f64) -> f64 {
    let dx = x - sx;
    let dy = y - sy;
    let r2 = dx * dx + dy * dy + delta2;
    if r2 > 0.0 {
        (dy * nx - dx * ny) * INV_TWO_PI / r2
    } else {
        0.0
    }
}

/// Assemble the influence matrix of K plates with one shed vortex each, row-major, of size
/// K(N+1) × K(N+1) where N is the per-plate element count (plates may differ in N).
///
/// Unknowns (columns): the bound circulations of plate 0, 1, …, then the shed vortex of each plate.
/// Rows: no-penetration at the control points of plate 0, 1, …, then one Kelvin row per plate
/// (Σ bound + shed of that plate). Diagonal blocks come from `diag` (the cached `self_influence`);
/// off-diagonal blocks and shed columns are built from the current frames.
pub fn assemble(
    plates: &[Plate],
    frames: &[Frame],
    diag: &[Vec<f64>],
    shed: &[(f64, f64)],
    delta: f64,
) -> (usize, Vec<f64>) {
    let kp = plates.len();
    let nb: usize = plates.iter().map(|p| p.n).sum();
    let size = nb + kp;
    let mut a = vec![0.0; size * size];
    let offs: Vec<usize> = plates
        .iter()
        .scan(0, |acc, p| {
            let o = *acc;
            *acc += p.n;
            Some(o)
        })
        .collect();
    let d2 = delta * delta;
    // Vortex-point positions of every plate, once.
    let vps: Vec<Vec<(f64, f64)>> = plates
        .iter()
        .zip(frames)
        .map(|(p, f)| p.s_vp.iter().map(|&s| f.point(s)).collect())
        .collect();
    for (p, (plate, fr)) in plates.iter().zip(frames).enumerate() {
        for j in 0..plate.n {
            let row = offs[p] + j;
            let (x, y) = fr.point(plate.s_cp[j]);
            let r = &mut a[row * size..(row + 1) * size];
            for (q, other) in plates.iter().enumerate() {
                if q == p {
                    r[offs[q]..offs[q] + other.n]
                        .copy_from_slice(&diag[p][j * other.n..(j + 1) * other.n]);
                } else {
                    for k in 0..other.n {
                        let (sx, sy) = vps[q][k];
                        r[offs[q] + k] = normal_influence(x, y, fr.nx, fr.ny, sx, sy, d2);
                    }
                }
                r[nb + q] = normal_influence(x, y, fr.nx, fr.ny, shed[q].0, shed[q].1, d2);
            }
        }
    }
    for (p, plate) in plates.iter().enumerate() {
        let row = nb + p;
        for k in 0..plate.n {
            a[row * size + offs[p] + k] = 1.0;
        }
        a[row * size + nb + p] = 1.0;
    }
    (size, a)
}

/// Shortest distance between two segments (for the collision check).
pub fn segment_distance(a0: (f64, f64), a1: (f64, f64), b0: (f64, f64), b1: (f64, f64)) -> f64 {
    fn point_seg(p: (f64, f64), s0: (f64, f64), s1: (f64, f64)) -> f64 {
        let (dx, dy) = (s1.0 - s0.0, s1.1 - s0.1);
        let l2 = dx * dx + dy * dy;
        let t = if l2 > 0.0 {
            (((p.0 - s0.0) * dx + (p.1 - s0.1) * dy) / l2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let (qx, qy) = (s0.0 + t * dx - p.0, s0.1 + t * dy - p.1);
        (qx * qx + qy * qy).sqrt()
    }
    fn orient(p: (f64, f64), q: (f64, f64), r: (f64, f64)) -> f64 {
        (q.0 - p.0) * (r.1 - p.1) - (q.1 - p.1) * (r.0 - p.0)
    }
    let d1 = orient(a0, a1, b0);
    let d2 = orient(a0, a1, b1);
    let d3 = orient(b0, b1, a0);
    let d4 = orient(b0, b1, a1);
    if d1 * d2 < 0.0 && d3 * d4 < 0.0 {
        return 0.0; // proper crossing
    }
    point_seg(a0, b0, b1)
        .min(point_seg(a1, b0, b1))
        .min(point_seg(b0, a0, a1))
        .min(point_seg(b1, a0, a1))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lattice_points_quarter_and_three_quarter() {
        let p = Plate::new(0.125, -0.5, 10, 0.0, 0.0);
        assert!((p.s_le + 0.0625).abs() < 1e-15);
        assert!((p.s_te - 0.1875).abs() < 1e-15);
        assert!((p.s_vp[0] - (p.s_le + 0.25 * p.dx)).abs() < 1e-15);
        assert!((p.s_cp[9] - (p.s_te - 0.25 * p.dx)).abs() < 1e-15);
    }

    #[test]
    fn cached_block_matches_direct_influence_at_any_pose() {
        let p = Plate::new(0.125, -0.5, 8, 0.3, -0.2);
        let diag = p.self_influence(0.0);
        let pose = Pose {
            h: 0.01,
            theta: 0.3,
            hdot: 0.0,
            thetadot: 0.0,
        };
        let f = p.frame(&pose);
        for j in 0..p.n {
            let (x, y) = f.point(p.s_cp[j]);
            for k in 0..p.n {
                let (sx, sy) = f.point(p.s_vp[k]);
                let direct = normal_influence(x, y, f.nx, f.ny, sx, sy, 0.0);
                assert!(
                    (direct - diag[j * p.n + k]).abs() < 1e-12 * diag[j * p.n + k].abs().max(1.0)
                );
            }
        }
    }

    #[test]
    fn segment_distance_cases() {
        assert!((segment_distance((0., 0.), (1., 0.), (0., 1.), (1., 1.)) - 1.0).abs() < 1e-15);
        assert_eq!(
            segment_distance((0., 0.), (1., 1.), (0., 1.), (1., 0.)),
            0.0
        );
        assert!((segment_distance((0., 0.), (1., 0.), (2., 0.), (3., 0.)) - 1.0).abs() < 1e-15);
    }
}
