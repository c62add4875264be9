//! Regularised point-vortex kernel (Krasny) and direct O(M·N) sums, parallel over targets.
//!
//! Convention (MODEL.md): circulation is positive clockwise. A vortex of strength Γ at r0 induces at r
//!
//! ```text
//! u =  Γ Δy / (2π (|Δ|² + δ²)),   v = −Γ Δx / (2π (|Δ|² + δ²)),   Δ = r − r0
//! ```
//!
//! δ = 0 is the singular kernel. A source that coincides with a target contributes nothing (its
//! numerator vanishes, and the 0/0 is defined as 0), so the self-term of a set is 0 for every δ.
//!
//! Determinism: every target's sum runs over the sources in their given order, and rayon only splits
//! the targets, so results are bit-identical for any number of threads.

use rayon::prelude::*;

/// 1/(2π).
pub const INV_TWO_PI: f64 = 0.159_154_943_091_895_35;

/// Targets per rayon task: large enough to amortise scheduling, small enough to balance 2+ cores.
const CHUNK: usize = 64;

/// Below this many pair interactions the sum runs on the calling thread (rayon costs more than it saves).
const SERIAL_PAIRS: usize = 1 << 15;

/// Velocity induced at one target by all sources, summed in source order.
#[inline]
pub fn velocity_at(
    tx: f64,
    ty: f64,
    sx: &[f64],
    sy: &[f64],
    gamma: &[f64],
    delta2: f64,
) -> (f64, f64) {
    let mut u = 0.0;
    let mut v = 0.0;
    for k in 0..sx.len() {
        let dx = tx - sx[k];
        let dy = ty - sy[k];
        let r2 = dx * dx + dy * dy + delta2;
        // 0/0 (coincident point, singular kernel) is defined as no contribution.
        let w = if r2 > 0.0 { gamma[k] / r2 } else { 0.0 };
        u += w * dy;
        v -= w * dx;
    }
    (u * INV_TWO_PI, v * INV_TWO_PI)
}

/// Velocity induced at targets (tx, ty) by point vortices (sx, sy, gamma) with Krasny core `delta`.
///
/// Writes into `u`, `v` (length of the targets). Panics only on mismatched lengths, which the
/// bindings check first.
pub fn induced_velocity(
    tx: &[f64],
    ty: &[f64],
    sx: &[f64],
    sy: &[f64],
    gamma: &[f64],
    delta: f64,
    u: &mut [f64],
    v: &mut [f64],
) {
    let m = tx.len();
    assert!(ty.len() == m && u.len() == m && v.len() == m);
    assert!(sy.len() == sx.len() && gamma.len() == sx.len());
    let delta2 = delta * delta;
    let body = |i0: usize, uc: &mut [f64], vc: &mut [f64]| {
        for (j, (uj, vj)) in uc.iter_mut().zip(vc.iter_mut()).enumerate() {
            let (a, b) = velocity_at(tx[i0 + j], ty[i0 + j], sx, sy, gamma, delta2);
            *uj = a;
            *vj = b;
        }
    };
    if m.saturating_mul(sx.len()) < SERIAL_PAIRS {
        body(0, u, v);
    } else {
        u.par_chunks_mut(CHUNK)
            .zip(v.par_chunks_mut(CHUNK))
            .enumerate()
            .for_each(|(c, (uc, vc))| body(c * CHUNK, uc, vc));
    }
}

/// Self-induced velocity of a set of point vortices (the self-term is 0).
pub fn self_induced_velocity(
    x: &[f64],
    y: &[f64],
    gamma: &[f64],
    delta: f64,
    u: &mut [f64],
    v: &mut [f64],
) {
    induced_velocity(x, y, x, y, gamma, delta, u, v);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unit_vortex_convention() {
        // A unit clockwise vortex at the origin gives v = −1/2π at (1, 0) and u = +1/2π at (0, 1).
        let (mut u, mut v) = (vec![0.0; 2], vec![0.0; 2]);
        induced_velocity(
            &[1.0, 0.0],
            &[0.0, 1.0],
            &[0.0],
            &[0.0],
            &[1.0],
            0.0,
            &mut u,
            &mut v,
        );
        assert!((v[0] + INV_TWO_PI).abs() < 1e-16 && u[0].abs() < 1e-16);
        assert!((u[1] - INV_TWO_PI).abs() < 1e-16 && v[1].abs() < 1e-16);
    }

    #[test]
    fn self_term_is_zero_for_singular_kernel() {
        let (mut u, mut v) = (vec![0.0; 1], vec![0.0; 1]);
        self_induced_velocity(&[0.3], &[0.2], &[5.0], 0.0, &mut u, &mut v);
        assert_eq!((u[0], v[0]), (0.0, 0.0));
    }

    #[test]
    fn parallel_equals_serial_bitwise() {
        let n = 3000;
        let x: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin()).collect();
        let y: Vec<f64> = (0..n).map(|i| (i as f64 * 0.11).cos()).collect();
        let g: Vec<f64> = (0..n).map(|i| ((i * 7919) % 13) as f64 - 6.0).collect();
        let (mut u, mut v) = (vec![0.0; n], vec![0.0; n]);
        self_induced_velocity(&x, &y, &g, 0.01, &mut u, &mut v);
        for i in 0..n {
            let (a, b) = velocity_at(x[i], y[i], &x, &y, &g, 1e-4);
            assert_eq!(a.to_bits(), u[i].to_bits());
            assert_eq!(b.to_bits(), v[i].to_bits());
        }
    }
}
