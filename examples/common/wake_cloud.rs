//! The wake-like test cloud of the FMM probe, the direct probe and the FMM bench: two rolled-up
//! sheets of n/2 vortices each over `length` m (a spiral every 0.5 m), opposite in sign, the upper
//! sheet first. Included with `#[path]` (examples and benches cannot share a module otherwise).

pub fn wake(n: usize, length: f64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let (mut x, mut y, mut g) = (Vec::new(), Vec::new(), Vec::new());
    let per = n / 2;
    for sign in [1.0, -1.0] {
        for k in 0..per {
            let s = k as f64 / per as f64 * length;
            let phase = (s / 0.5).fract();
            let centre = (s / 0.5).floor() * 0.5 + 0.25;
            let (ang, rad) = (12.0 * phase, 0.06 * phase.sqrt());
            x.push(centre + rad * ang.cos());
            y.push(sign * (0.0625 + rad * ang.sin()));
            g.push(sign * 0.01 * (6.0 * phase).sin());
        }
    }
    (x, y, g)
}
