//! The second-order Butterworth low-pass the rate loops read the gyro
//! through, as PX4 filters its gyro (`IMU_GYRO_CUTOFF`, PX4
//! `src/lib/mathlib/math/filter/LowPassFilter2p.hpp`: bilinear transform
//! with the cutoff pre-warped, direct form II).
//!
//! Why: the hull is a membrane structure whose first wet bending mode
//! (8.27 Hz on the cloudship, lower on bigger hulls) shakes the gondola
//! where the IMU sits. A rate loop fed with that vibration drives the
//! thrusters at the mode's frequency, which feeds the mode. At a 2 Hz cutoff
//! the filter takes 12 dB per octave off everything above: about 25 dB
//! (×0.06) at 8.3 Hz, while its phase lag at the yaw-rate loop's 0.64 Hz
//! crossover is 27°.

use std::f64::consts::PI;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LowPass2 {
    cutoff_hz: f64,
    sample_hz: f64,
    b: [f64; 3],
    a: [f64; 2],
    delay: [f64; 2],
    primed: bool,
}

impl LowPass2 {
    /// A filter at `cutoff_hz` for samples at `sample_hz`; a cutoff of zero
    /// or less (PX4: "0 disables"), not finite, or at or above Nyquist
    /// passes the signal through.
    pub fn new(sample_hz: f64, cutoff_hz: f64) -> Self {
        let mut f = LowPass2 {
            cutoff_hz: f64::NAN,
            sample_hz,
            b: [1.0, 0.0, 0.0],
            a: [0.0, 0.0],
            delay: [0.0; 2],
            primed: false,
        };
        f.set_cutoff(cutoff_hz);
        f
    }

    pub fn cutoff_hz(&self) -> f64 {
        self.cutoff_hz
    }

    /// Changes the cutoff (a parameter changed); the state is kept only if
    /// the cutoff is the same.
    pub fn set_cutoff(&mut self, cutoff_hz: f64) {
        if cutoff_hz == self.cutoff_hz {
            return;
        }
        self.cutoff_hz = cutoff_hz;
        self.primed = false;
        let fs = self.sample_hz;
        if !(cutoff_hz > 0.0 && cutoff_hz.is_finite() && fs.is_finite() && cutoff_hz < 0.5 * fs) {
            self.b = [1.0, 0.0, 0.0];
            self.a = [0.0, 0.0];
            return;
        }
        let fr = fs / cutoff_hz;
        let ohm = (PI / fr).tan();
        let c = 1.0 + 2.0 * (PI / 4.0).cos() * ohm + ohm * ohm;
        let b0 = ohm * ohm / c;
        self.b = [b0, 2.0 * b0, b0];
        self.a = [
            2.0 * (ohm * ohm - 1.0) / c,
            (1.0 - 2.0 * (PI / 4.0).cos() * ohm + ohm * ohm) / c,
        ];
    }

    /// Filters one sample. The first sample (and any after a non-finite
    /// one) sets the state to steady at its value, so the output starts
    /// without a transient.
    pub fn apply(&mut self, x: f64) -> f64 {
        if !x.is_finite() {
            self.primed = false;
            return self.output_of_state();
        }
        if !self.primed {
            self.reset(x);
        }
        let w = x - self.delay[0] * self.a[0] - self.delay[1] * self.a[1];
        let y = w * self.b[0] + self.delay[0] * self.b[1] + self.delay[1] * self.b[2];
        self.delay[1] = self.delay[0];
        self.delay[0] = w;
        y
    }

    fn reset(&mut self, x: f64) {
        // Direct form II steady state: w = x / (1 + a1 + a2).
        let w = x / (1.0 + self.a[0] + self.a[1]);
        self.delay = [w, w];
        self.primed = true;
    }

    fn output_of_state(&self) -> f64 {
        self.delay[0] * (self.b[0] + self.b[1]) + self.delay[1] * self.b[2]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Amplitude of the steady response to a sine of `hz`.
    fn gain(f: &mut LowPass2, hz: f64) -> f64 {
        let fs = 250.0;
        let mut peak: f64 = 0.0;
        for i in 0..5000 {
            let y = f.apply((2.0 * PI * hz * i as f64 / fs).sin());
            if i > 2500 {
                peak = peak.max(y.abs());
            }
        }
        peak
    }

    #[test]
    fn butterworth_gains() {
        // −3 dB at the cutoff, 12 dB per octave above, unity at DC.
        let mut f = LowPass2::new(250.0, 2.0);
        assert!((gain(&mut f, 2.0) - 0.5f64.sqrt()).abs() < 0.01);
        let mut f = LowPass2::new(250.0, 2.0);
        let g8 = gain(&mut f, 8.27);
        println!("2 Hz Butterworth at 8.27 Hz: ×{g8:.4}");
        assert!((g8 - 1.0 / (1.0 + (8.27f64 / 2.0).powi(4)).sqrt()).abs() < 0.003);
        let mut f = LowPass2::new(250.0, 2.0);
        f.apply(3.0);
        assert!((f.apply(3.0) - 3.0).abs() < 1e-12);
    }

    #[test]
    fn disabled_and_bad_inputs() {
        let mut f = LowPass2::new(250.0, 0.0);
        assert_eq!(f.apply(1.5), 1.5);
        let mut f = LowPass2::new(250.0, f64::NAN);
        assert_eq!(f.apply(-2.0), -2.0);
        let mut f = LowPass2::new(250.0, 2.0);
        f.apply(1.0);
        assert!(f.apply(f64::NAN).is_finite());
        assert!((f.apply(1.0) - 1.0).abs() < 1e-12);
    }
}
