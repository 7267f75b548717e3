//! The copter's flight battery: charge drawn by the motors and the
//! avionics, and what a current-sensing power module reads of it.
//!
//! In: the rotors' thrust as a fraction of hover thrust, whether the motors
//! are armed, and `dt_s`. Out: current (A), charge and energy drawn (mAh,
//! Wh), pack voltage (V) and the charge left (%).
//!
//! Model: disarmed, only the avionics draw [`BatteryParams::idle_current_a`];
//! armed, the current rises from it to [`BatteryParams::hover_current_a`] at
//! hover thrust as thrust^1.5 (ideal rotor power P ∝ T^1.5 at a constant
//! pack voltage). The open-circuit voltage falls linearly from full to
//! empty with the charge used. `capacity_mah = None` is an endless pack:
//! the charge is counted, the voltage stays full and 100 % is left.
//!
//! Known limitations: no voltage sag under load (no internal resistance),
//! no temperature, no cell voltages; the linear discharge curve is not a
//! LiPo's knee.

use super::{non_negative, positive, PhysicsError};

/// Thrust the motors make armed on the ground at MOT_SPIN_ARM, as a
/// fraction of hover thrust (ArduCopter's default MOT_SPIN_ARM 0.10 of
/// throttle).
pub const GROUND_IDLE_THRUST_RATIO: f64 = 0.1;
/// Default pack voltage when full, V (3S LiPo at 4.2 V a cell: the 12.6 V
/// tandem-sitl always reported).
pub const DEFAULT_FULL_VOLTAGE_V: f64 = 12.6;
/// Default pack voltage when empty, V (3S at 3.5 V a cell).
pub const DEFAULT_EMPTY_VOLTAGE_V: f64 = 10.5;
/// Default current at hover thrust, A (a 1.5 kg quad on a 3S pack).
pub const DEFAULT_HOVER_CURRENT_A: f64 = 15.0;
/// Default current of the avionics with the motors off, A.
pub const DEFAULT_IDLE_CURRENT_A: f64 = 0.5;
/// Milliamp-hours in a coulomb-second: 1 A for 1 s is 1000/3600 mAh.
const MAH_PER_AMP_SECOND: f64 = 1000.0 / 3600.0;
/// Watt-hours in a joule.
const WH_PER_JOULE: f64 = 1.0 / 3600.0;

/// A battery's parameters (ArduPilot BATT_CAPACITY and a power model).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BatteryParams {
    /// BATT_CAPACITY, mAh (> 0); `None`: an endless pack (the default,
    /// so that nothing that does not ask for a battery runs one down).
    pub capacity_mah: Option<f64>,
    /// Voltage of the full pack, V (> 0).
    pub full_voltage_v: f64,
    /// Voltage of the empty pack, V (≥ 0, at most `full_voltage_v`).
    pub empty_voltage_v: f64,
    /// Current at hover thrust, A (≥ `idle_current_a`).
    pub hover_current_a: f64,
    /// Current with the motors disarmed, A (≥ 0).
    pub idle_current_a: f64,
}

impl Default for BatteryParams {
    fn default() -> Self {
        Self {
            capacity_mah: None,
            full_voltage_v: DEFAULT_FULL_VOLTAGE_V,
            empty_voltage_v: DEFAULT_EMPTY_VOLTAGE_V,
            hover_current_a: DEFAULT_HOVER_CURRENT_A,
            idle_current_a: DEFAULT_IDLE_CURRENT_A,
        }
    }
}

impl BatteryParams {
    pub fn validate(&self) -> Result<(), PhysicsError> {
        if let Some(capacity_mah) = self.capacity_mah {
            positive("battery.capacity_mah", capacity_mah)?;
        }
        positive("battery.full_voltage_v", self.full_voltage_v)?;
        non_negative("battery.empty_voltage_v", self.empty_voltage_v)?;
        non_negative("battery.idle_current_a", self.idle_current_a)?;
        non_negative("battery.hover_current_a", self.hover_current_a)?;
        if self.empty_voltage_v > self.full_voltage_v {
            return Err(PhysicsError::Inconsistent {
                name: "battery.empty_voltage_v",
                why: "the empty voltage must not exceed the full voltage",
            });
        }
        if self.hover_current_a < self.idle_current_a {
            return Err(PhysicsError::Inconsistent {
                name: "battery.hover_current_a",
                why: "the hover current must not be below the idle current",
            });
        }
        Ok(())
    }
}

/// A battery being drawn on.
#[derive(Debug, Clone, PartialEq)]
pub struct Battery {
    pub params: BatteryParams,
    current_a: f64,
    consumed_mah: f64,
    consumed_wh: f64,
}

impl Battery {
    /// A full battery, drawing its idle current.
    pub fn new(params: BatteryParams) -> Result<Self, PhysicsError> {
        params.validate()?;
        Ok(Self {
            params,
            current_a: params.idle_current_a,
            consumed_mah: 0.0,
            consumed_wh: 0.0,
        })
    }

    /// The current at `thrust_ratio` of hover thrust, A.
    pub fn current_at(&self, thrust_ratio: f64, armed: bool) -> f64 {
        let p = &self.params;
        if !armed {
            return p.idle_current_a;
        }
        let ratio = if thrust_ratio.is_finite() {
            thrust_ratio.max(0.0)
        } else {
            0.0
        };
        p.idle_current_a + (p.hover_current_a - p.idle_current_a) * ratio.powf(1.5)
    }

    /// Draws for `dt_s` at `thrust_ratio` of hover thrust (0 while the
    /// motors are stopped). A non-finite or negative `dt_s` draws nothing.
    pub fn step(&mut self, thrust_ratio: f64, armed: bool, dt_s: f64) {
        self.current_a = self.current_at(thrust_ratio, armed);
        if !dt_s.is_finite() || dt_s <= 0.0 {
            return;
        }
        // Energy at the voltage before this step's charge is drawn.
        self.consumed_wh += self.voltage_v() * self.current_a * dt_s * WH_PER_JOULE;
        self.consumed_mah += self.current_a * dt_s * MAH_PER_AMP_SECOND;
    }

    /// The current drawn in the last step, A.
    pub fn current_a(&self) -> f64 {
        self.current_a
    }

    /// Charge drawn since full, mAh.
    pub fn consumed_mah(&self) -> f64 {
        self.consumed_mah
    }

    /// Energy drawn since full, Wh.
    pub fn consumed_wh(&self) -> f64 {
        self.consumed_wh
    }

    /// The fraction of the capacity used, in [0, 1] (0 for an endless pack).
    fn used_fraction(&self) -> f64 {
        match self.params.capacity_mah {
            Some(capacity_mah) => (self.consumed_mah / capacity_mah).clamp(0.0, 1.0),
            None => 0.0,
        }
    }

    /// Pack voltage, V.
    pub fn voltage_v(&self) -> f64 {
        let p = &self.params;
        p.full_voltage_v - (p.full_voltage_v - p.empty_voltage_v) * self.used_fraction()
    }

    /// Charge left, % (ArduPilot's `capacity_remaining_pct`:
    /// 100 × (1 − consumed / capacity), clamped to 0..100, truncated).
    pub fn remaining_pct(&self) -> u8 {
        match self.params.capacity_mah {
            Some(capacity_mah) => {
                (100.0 * (1.0 - self.consumed_mah / capacity_mah)).clamp(0.0, 100.0) as u8
            }
            None => 100,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pack(capacity_mah: f64) -> Battery {
        Battery::new(BatteryParams {
            capacity_mah: Some(capacity_mah),
            ..BatteryParams::default()
        })
        .expect("battery")
    }

    /// GIVEN a battery WHEN drawn at hover thrust THEN the current is the
    /// hover current, at twice hover thrust 2^1.5 times the motors' share,
    /// disarmed the idle current whatever the thrust.
    #[test]
    fn current_follows_thrust_to_the_power_one_and_a_half() {
        let b = pack(5000.0);
        let (idle, hover) = (DEFAULT_IDLE_CURRENT_A, DEFAULT_HOVER_CURRENT_A);
        assert!((b.current_at(1.0, true) - hover).abs() < 1e-12);
        let twice = idle + (hover - idle) * 2f64.powf(1.5);
        assert!((b.current_at(2.0, true) - twice).abs() < 1e-9);
        assert_eq!(b.current_at(1.0, false), idle);
        assert_eq!(b.current_at(f64::NAN, true), idle);
    }

    /// GIVEN a 1000 mAh pack WHEN it hovers for 60 s at 15 A THEN it has
    /// drawn 250 mAh, 75 % is left, the voltage is a quarter of the way
    /// down, and the energy is the charge times the falling voltage.
    #[test]
    fn charge_remaining_and_voltage_after_a_minute_at_hover() {
        let mut b = pack(1000.0);
        for _ in 0..6000 {
            b.step(1.0, true, 0.01);
        }
        assert!(
            (b.consumed_mah() - 250.0).abs() < 1e-6,
            "{}",
            b.consumed_mah()
        );
        assert_eq!(b.remaining_pct(), 75);
        let v = DEFAULT_FULL_VOLTAGE_V - 0.25 * (DEFAULT_FULL_VOLTAGE_V - DEFAULT_EMPTY_VOLTAGE_V);
        assert!((b.voltage_v() - v).abs() < 1e-9);
        // Mean voltage over the minute × 0.25 Ah.
        let wh = 0.25 * (DEFAULT_FULL_VOLTAGE_V + v) / 2.0;
        assert!((b.consumed_wh() - wh).abs() < 1e-3, "{}", b.consumed_wh());
    }

    /// GIVEN a pack WHEN drawn past empty THEN 0 % and the empty voltage,
    /// never below; an endless pack stays at 100 % and full voltage.
    #[test]
    fn remaining_clamps_and_an_endless_pack_never_empties() {
        let mut b = pack(10.0);
        for _ in 0..1000 {
            b.step(1.0, true, 0.1);
        }
        assert_eq!(b.remaining_pct(), 0);
        assert_eq!(b.voltage_v(), DEFAULT_EMPTY_VOLTAGE_V);
        let mut endless = Battery::new(BatteryParams::default()).expect("battery");
        for _ in 0..1000 {
            endless.step(1.0, true, 0.1);
        }
        assert!(endless.consumed_mah() > 400.0);
        assert_eq!(endless.remaining_pct(), 100);
        assert_eq!(endless.voltage_v(), DEFAULT_FULL_VOLTAGE_V);
    }

    #[test]
    fn bad_parameters_name_the_key() {
        let bad = BatteryParams {
            capacity_mah: Some(0.0),
            ..BatteryParams::default()
        };
        assert!(Battery::new(bad)
            .unwrap_err()
            .to_string()
            .contains("battery.capacity_mah"));
        let bad = BatteryParams {
            hover_current_a: 0.1,
            ..BatteryParams::default()
        };
        assert!(bad.validate().is_err());
    }
}
