//! The flight battery: the electrical power the thrusters draw and what a
//! power module on the pack would read (voltage and current).
//!
//! Each thruster's shaft power is the momentum-theory ideal power of a
//! propeller giving thrust T, P = |T|^{3/2} / √(2ρA), divided by the
//! propulsive efficiency (figure of merit × motor × ESC); reverse thrust
//! costs the same. The pack is an open-circuit voltage falling linearly
//! with the charge drawn, behind an internal resistance, so a heavy draw
//! sags the voltage as a real pack does. Pure: the simulator steps it with
//! the thrust of its state.

use crate::config::{BatterySpec, ThrusterSpec};

/// What a power module reads: the pack's terminal voltage and current.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PowerReading {
    pub voltage_v: f64,
    pub current_a: f64,
}

/// The battery model (immutable) and its charge (the state).
#[derive(Debug, Clone)]
pub struct Battery {
    spec: BatterySpec,
    /// √(2A) per thruster: √(2ρA) over √ρ.
    disk_factor: Vec<f64>,
    /// Charge left, C.
    charge_c: f64,
    last: PowerReading,
}

impl Battery {
    /// `thrusters` in the model's order (the order of `State::thrust`).
    pub fn new(spec: &BatterySpec, thrusters: &[ThrusterSpec]) -> Self {
        let disk_factor = thrusters
            .iter()
            .map(|t| {
                // Validation requires a diameter when the model has a battery.
                let d = t.propeller_diameter_m.unwrap_or(f64::INFINITY);
                (2.0 * std::f64::consts::PI * d * d / 4.0).sqrt()
            })
            .collect();
        let mut battery = Battery {
            spec: spec.clone(),
            disk_factor,
            charge_c: spec.initial_charge * capacity_c(spec),
            last: PowerReading {
                voltage_v: 0.0,
                current_a: 0.0,
            },
        };
        battery.last.voltage_v = battery.open_circuit_v();
        battery
    }

    /// Open-circuit voltage at the present charge.
    fn open_circuit_v(&self) -> f64 {
        let s = &self.spec;
        let soc = self.state_of_charge();
        f64::from(s.cells) * (s.cell_empty_v + (s.cell_full_v - s.cell_empty_v) * soc)
    }

    pub fn state_of_charge(&self) -> f64 {
        (self.charge_c / capacity_c(&self.spec)).clamp(0.0, 1.0)
    }

    /// Electrical power drawn with the thrusts `thrust_n` in air of
    /// density `rho`, W.
    pub fn power_w(&self, thrust_n: &[f64], rho: f64) -> f64 {
        if rho <= 0.0 {
            // No air, no propeller thrust to pay for (vacuum validation runs).
            return self.spec.avionics_power_w;
        }
        let shaft: f64 = thrust_n
            .iter()
            .zip(&self.disk_factor)
            .map(|(t, k)| t.abs().powf(1.5) / (k * rho.sqrt()))
            .sum();
        shaft / self.spec.propulsive_efficiency + self.spec.avionics_power_w
    }

    /// Draws `power_w` for `dt` s. An empty pack gives nothing: the
    /// reading falls to zero volts and the caller cuts the motors.
    pub fn draw(&mut self, power_w: f64, dt: f64) -> PowerReading {
        let v_oc = self.open_circuit_v();
        let r = self.spec.internal_resistance_ohm;
        // Terminal voltage V with V = V_oc − I·R and P = V·I: the larger
        // root of V² − V_oc·V + P·R = 0. Past the largest power the pack can
        // give (V_oc²/4R) it delivers that.
        let disc = (v_oc * v_oc - 4.0 * power_w * r).max(0.0);
        let voltage = if self.charge_c > 0.0 {
            0.5 * (v_oc + disc.sqrt())
        } else {
            0.0
        };
        let current = if voltage > 0.0 {
            power_w / voltage
        } else {
            0.0
        };
        self.charge_c = (self.charge_c - current * dt).max(0.0);
        self.last = PowerReading {
            voltage_v: voltage,
            current_a: current,
        };
        self.last
    }

    pub fn reading(&self) -> PowerReading {
        self.last
    }

    pub fn is_empty(&self) -> bool {
        self.charge_c <= 0.0
    }
}

fn capacity_c(spec: &BatterySpec) -> f64 {
    spec.capacity_mah * 3.6
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec() -> BatterySpec {
        toml::from_str("capacity_mah = 1000.0\ncells = 4\n").unwrap()
    }

    fn thruster(d: f64) -> ThrusterSpec {
        toml::from_str(&format!(
            "name = \"m\"\non = \"g\"\nchannel = 0\nposition_m = [0.0, 0.0, 0.0]\n\
             direction = [1.0, 0.0, 0.0]\nmax_thrust_n = 10.0\ntime_constant_s = 0.05\n\
             propeller_diameter_m = {d}\n"
        ))
        .unwrap()
    }

    #[test]
    fn ideal_power_of_momentum_theory() {
        let b = Battery::new(&spec(), &[thruster(0.25)]);
        let (t, rho) = (10.0_f64, 1.2_f64);
        let area = std::f64::consts::PI * 0.25 * 0.25 / 4.0;
        let ideal = t.powf(1.5) / (2.0 * rho * area).sqrt();
        let p = b.power_w(&[t], rho);
        assert!((p - (ideal / 0.55 + 3.0)).abs() < 1e-9, "{p} vs {ideal}");
        // Reverse thrust draws the same.
        assert_eq!(b.power_w(&[-t], rho), p);
    }

    #[test]
    fn charge_falls_by_current_times_time_and_voltage_sags_under_load() {
        let mut b = Battery::new(&spec(), &[thruster(0.25)]);
        assert!((b.reading().voltage_v - 16.8).abs() < 1e-12);
        let r = b.draw(100.0, 36.0);
        // 100 W at about 16.8 V for 36 s: 6 A, 0.06 Ah of 1 Ah.
        assert!(r.voltage_v < 16.8 && r.voltage_v > 16.6, "{r:?}");
        assert!((r.voltage_v * r.current_a - 100.0).abs() < 1e-9);
        let drawn_ah = r.current_a * 36.0 / 3600.0;
        assert!((1.0 - b.state_of_charge() - drawn_ah).abs() < 1e-12);
        // Open-circuit voltage follows the charge: 4 × (3.5 + 0.7 × soc).
        let idle = b.draw(0.0, 1e-9);
        assert!((idle.voltage_v - 4.0 * (3.5 + 0.7 * b.state_of_charge())).abs() < 1e-9);
    }

    #[test]
    fn an_empty_pack_gives_nothing() {
        let mut b = Battery::new(&spec(), &[thruster(0.25)]);
        for _ in 0..100 {
            b.draw(1000.0, 100.0);
        }
        assert!(b.is_empty());
        let r = b.draw(50.0, 1.0);
        assert_eq!((r.voltage_v, r.current_a), (0.0, 0.0));
    }
}
