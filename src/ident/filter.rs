//! Zero-phase low-pass filtering and differentiation of uniformly sampled signals.
//!
//! The low-pass is a 4th-order Butterworth, two cascaded biquads (the `biquad` crate's
//! Audio-EQ-cookbook low-pass sections with Q = 1/(2 cos(π/8)) = 0.5412 and
//! 1/(2 cos(3π/8)) = 1.3066), run forward then backward (`filtfilt`): zero phase, magnitude
//! |H(f)|² = 1/(1 + (f/f_c)⁸) squared, i.e. −6 dB at f_c. The ends are padded with the
//! signal's odd reflection (as scipy's `filtfilt`) over [`pad_len`] samples, and each pass
//! starts from the steady state of its first padded sample, so a signal that starts and
//! ends at rest passes without edge transients.

use biquad::{Biquad, Coefficients, DirectForm2Transposed, ToHertz, Type};

use super::IdentError;

/// Q of the two sections of a 4th-order Butterworth low-pass.
pub const BUTTERWORTH4_Q: [f64; 2] = [0.541_196_100_146_197, 1.306_562_964_876_376_5];

/// A zero-phase 4th-order Butterworth low-pass at `cutoff_hz` for data at `rate_hz`.
#[derive(Clone, Copy, Debug)]
pub struct ZeroPhaseLowPass {
    sections: [Coefficients<f64>; 2],
    pub rate_hz: f64,
    pub cutoff_hz: f64,
}

/// Samples of odd-reflection padding at each end: six time constants of the cut-off
/// (6 f_s / f_c), at most the signal's length − 1.
pub fn pad_len(rate_hz: f64, cutoff_hz: f64, n: usize) -> usize {
    ((6.0 * rate_hz / cutoff_hz).ceil() as usize).min(n.saturating_sub(1))
}

impl ZeroPhaseLowPass {
    /// Needs 0 < cutoff < rate / 2 (finite).
    pub fn new(rate_hz: f64, cutoff_hz: f64) -> Result<Self, IdentError> {
        if !(rate_hz.is_finite() && rate_hz > 0.0) {
            return Err(IdentError::Filter(format!(
                "data rate {rate_hz} Hz must be finite and > 0"
            )));
        }
        if !(cutoff_hz.is_finite() && cutoff_hz > 0.0 && cutoff_hz < 0.5 * rate_hz) {
            return Err(IdentError::Filter(format!(
                "cut-off {cutoff_hz} Hz must be > 0 and below the Nyquist frequency {} Hz",
                0.5 * rate_hz
            )));
        }
        let mk = |q: f64| {
            Coefficients::<f64>::from_params(Type::LowPass, rate_hz.hz(), cutoff_hz.hz(), q)
                .map_err(|e| IdentError::Filter(format!("{e:?}")))
        };
        Ok(Self {
            sections: [mk(BUTTERWORTH4_Q[0])?, mk(BUTTERWORTH4_Q[1])?],
            rate_hz,
            cutoff_hz,
        })
    }

    fn pass(&self, x: &mut [f64]) {
        let Some(&first) = x.first() else { return };
        for c in self.sections {
            let mut f = DirectForm2Transposed::<f64>::new(c);
            // settle on the first value (DC gain 1): the pass starts in steady state
            let settle = (20.0 * self.rate_hz / self.cutoff_hz).ceil() as usize;
            let mut y0 = first;
            for _ in 0..settle.max(1) {
                y0 = f.run(first);
            }
            let _ = y0;
            for v in x.iter_mut() {
                *v = f.run(*v);
            }
        }
    }

    /// The filtered signal (same length); empty in, empty out.
    pub fn apply(&self, x: &[f64]) -> Vec<f64> {
        let n = x.len();
        if n < 2 {
            return x.to_vec();
        }
        let p = pad_len(self.rate_hz, self.cutoff_hz, n);
        let mut buf = Vec::with_capacity(n + 2 * p);
        buf.extend((1..=p).rev().map(|k| 2.0 * x[0] - x[k]));
        buf.extend_from_slice(x);
        buf.extend((1..=p).map(|k| 2.0 * x[n - 1] - x[n - 1 - k]));
        self.pass(&mut buf);
        buf.reverse();
        self.pass(&mut buf);
        buf.reverse();
        buf[p..p + n].to_vec()
    }
}

/// dx/dt by central differences (x_{k+1} − x_{k−1}) / (2 dt), one-sided at the ends.
pub fn derivative(x: &[f64], dt: f64) -> Vec<f64> {
    let n = x.len();
    match n {
        0 => vec![],
        1 => vec![0.0],
        _ => (0..n)
            .map(|k| {
                if k == 0 {
                    (x[1] - x[0]) / dt
                } else if k == n - 1 {
                    (x[n - 1] - x[n - 2]) / dt
                } else {
                    (x[k + 1] - x[k - 1]) / (2.0 * dt)
                }
            })
            .collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sine(f: f64, fs: f64, n: usize, phase: f64) -> Vec<f64> {
        (0..n)
            .map(|k| (2.0 * std::f64::consts::PI * f * k as f64 / fs + phase).sin())
            .collect()
    }

    #[test]
    fn passband_is_kept_without_phase_and_the_cutoff_is_minus_6_db() {
        let (fs, n) = (1000.0, 20_000);
        let lp = ZeroPhaseLowPass::new(fs, 20.0).unwrap();
        // 1 Hz: |H|² = 1/(1 + (1/20)^8) ≈ 1 − 4e-11, no phase lag
        let x = sine(1.0, fs, n, 0.3);
        let y = lp.apply(&x);
        let err = x
            .iter()
            .zip(&y)
            .skip(2000)
            .take(n - 4000)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(err < 1e-6, "1 Hz error {err}");
        // at f_c the zero-phase gain is |H(f_c)|² = 1/2 (−6 dB)
        let x = sine(20.0, fs, n, 0.0);
        let y = lp.apply(&x);
        let rms = |v: &[f64]| (v[5000..15000].iter().map(|a| a * a).sum::<f64>() / 10000.0).sqrt();
        assert!(
            (rms(&y) / rms(&x) - 0.5).abs() < 1e-3,
            "gain at fc {}",
            rms(&y) / rms(&x)
        );
        // 100 Hz is cut: |H|² ≈ 1/(1+5^8) ≈ 2.6e-6
        let x = sine(100.0, fs, n, 0.0);
        assert!(rms(&lp.apply(&x)) / rms(&x) < 1e-5);
    }

    #[test]
    fn a_constant_and_a_ramp_pass_unchanged_to_the_ends() {
        let lp = ZeroPhaseLowPass::new(1000.0, 10.0).unwrap();
        let c = vec![2.5; 3000];
        assert!(lp.apply(&c).iter().all(|v| (v - 2.5).abs() < 1e-9));
        // odd reflection continues a ramp exactly
        let r: Vec<f64> = (0..3000).map(|k| 0.1 + 1e-3 * k as f64).collect();
        let y = lp.apply(&r);
        let err = r.iter().zip(&y).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        assert!(err < 1e-6, "{err}");
    }

    #[test]
    fn bad_cutoffs_are_refused_with_the_reason() {
        assert!(matches!(ZeroPhaseLowPass::new(1000.0, 600.0), Err(IdentError::Filter(m)) if m.contains("Nyquist")));
        assert!(ZeroPhaseLowPass::new(1000.0, 0.0).is_err());
        assert!(ZeroPhaseLowPass::new(f64::NAN, 10.0).is_err());
    }

    #[test]
    fn central_differences_are_exact_on_a_parabola() {
        let dt = 1e-3;
        let x: Vec<f64> = (0..100).map(|k| 3.0 * (k as f64 * dt).powi(2)).collect();
        let d = derivative(&x, dt);
        for (k, v) in d.iter().enumerate().skip(1).take(98) {
            assert!((v - 6.0 * k as f64 * dt).abs() < 1e-9);
        }
    }
}
