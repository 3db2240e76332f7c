//! What lies between the controller and a real plant: the sensors it reads, the motor
//! that makes its torque, and the disturbances nobody commands. Each is off by
//! default (the book's ideal loop: exact state, torque at once); the simulator routes
//! a run with all of them off through its ideal path, bit for bit as before.

use crate::lane::Lane;
use crate::model::State;

/// How the controller gets the joint speeds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SpeedSource {
    /// Measured directly (a tachometer, or the true speed), plus its noise.
    #[default]
    Measured,
    /// Estimated from the measured angles by a backward difference over one control
    /// period (optionally low-pass filtered), plus the speed noise.
    Difference,
}

/// The sensors: encoders, noise, estimation and delay.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sensor {
    /// Encoder counts per revolution (0: exact angles). Angles read to the nearest count.
    pub encoder_counts: u32,
    /// How the speeds are got: measured or by a backward difference.
    pub speed: SpeedSource,
    /// Cut-off of a first-order low-pass on the estimated speeds, Hz (0: none).
    pub speed_cutoff: f64,
    /// Standard deviations of Gaussian noise on (q1, q2, dq1, dq2), rad and rad/s.
    pub noise: [f64; 4],
    /// Transport delay of the measurement, in control periods.
    pub delay_periods: u32,
}

impl Sensor {
    pub(crate) const EXACT: Sensor = Sensor {
        encoder_counts: 0,
        speed: SpeedSource::Measured,
        speed_cutoff: 0.0,
        noise: [0.0; 4],
        delay_periods: 0,
    };

    /// The controller reads the exact state.
    pub fn is_exact(&self) -> bool {
        self.encoder_counts == 0
            && self.speed == SpeedSource::Measured
            && self.noise == [0.0; 4]
            && self.delay_periods == 0
    }
}

/// The motor: a first-order response per control step, torque noise, saturation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Motor {
    /// `u = u_prev + k (u_desired - u_prev)` each control step (1: at once).
    pub response: f64,
    /// Standard deviation of Gaussian noise on the applied torque, N m.
    pub torque_noise: f64,
}

impl Motor {
    pub(crate) const IDEAL: Motor = Motor {
        response: 1.0,
        torque_noise: 0.0,
    };

    /// The motor makes the torque asked for: at once, without noise.
    pub fn is_ideal(&self) -> bool {
        self.response == 1.0 && self.torque_noise == 0.0
    }
}

/// A joint of the arm.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Joint {
    /// Joint 1, driven by the motor.
    Shoulder,
    /// Joint 2, free.
    Elbow,
}

/// A torque pulse on one joint, Gaussian in time: `amplitude exp(-(t - centre)^2 /
/// (2 width^2))`, added after the motor's saturation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pulse {
    /// The joint the pulse acts on.
    pub joint: Joint,
    /// The centre, s.
    pub t: f64,
    /// The standard deviation in time, s.
    pub width: f64,
    /// The peak torque, N m.
    pub amplitude: f64,
}

impl Pulse {
    /// Beyond this many widths from its centre a pulse is taken as zero (its tail is
    /// below 1e-14 of the peak), so a run pays only for the pulses near it.
    pub(super) const REACH: f64 = 8.0;

    /// The pulse's torque at each lane's time `t`, N m (zero where its tail is below
    /// 1e-14 of the peak).
    #[inline(always)]
    pub fn torque<L: Lane>(&self, t: L) -> L {
        let s = (t - L::splat(self.t)) / L::splat(self.width);
        let off = s.abs().gt(L::splat(Self::REACH));
        let zero = L::splat(0.0);
        if L::all(off) {
            return zero;
        }
        let on = L::splat(self.amplitude) * crate::math::exp(L::splat(-0.5) * s * s);
        L::select(off, zero, on)
    }
}

/// The torques of all pulses at each lane's time `t` on (shoulder, elbow). Inlined where
/// it is called, as the sensors' and the motor's code is: the step compiled for FMA then
/// runs their fused multiply-adds as instructions, not calls.
#[inline(always)]
pub fn pulse_torques<L: Lane>(pulses: &[Pulse], t: L) -> [L; 2] {
    let mut tau = [L::splat(0.0); 2];
    for p in pulses {
        let i = match p.joint {
            Joint::Shoulder => 0,
            Joint::Elbow => 1,
        };
        tau[i] = tau[i] + p.torque(t);
    }
    tau
}

/// Everything between the controller and the plant.
#[derive(Debug, Clone, PartialEq)]
pub struct Hardware {
    /// What the controller reads.
    pub sensor: Sensor,
    /// What makes the torque.
    pub motor: Motor,
    /// The disturbance pulses, added after the saturation.
    pub pulses: Vec<Pulse>,
    /// The noise generator's seed.
    pub seed: u32,
}

impl Default for Hardware {
    fn default() -> Self {
        Self::IDEAL
    }
}

impl Hardware {
    pub(crate) const IDEAL: Hardware = Hardware {
        sensor: Sensor::EXACT,
        motor: Motor::IDEAL,
        pulses: Vec::new(),
        seed: 0,
    };

    /// The controller must run sampled: it reads a sensor or drives a motor that is
    /// not ideal.
    pub fn is_sampled(&self) -> bool {
        !(self.sensor.is_exact() && self.motor.is_ideal())
    }

    /// The ideal loop of the book: exact sensors, an ideal motor, no disturbance.
    pub fn is_ideal(&self) -> bool {
        !self.is_sampled() && self.pulses.is_empty()
    }
}

/// The running state of the sensors and the motor: what they remember from one
/// control instant to the next.
#[derive(Debug, Clone)]
pub(crate) struct Instruments {
    /// True states of the last `delay_periods + 1` instants: a ring whose oldest entry
    /// is at `oldest`.
    history: Vec<State>,
    oldest: usize,
    /// The angles measured at the last instant, for the backward difference.
    last_angles: Option<[f64; 2]>,
    /// The low-pass filter's output.
    filtered: [f64; 2],
    /// The low-pass filter's period, cut-off and gain, once computed.
    low_pass: Option<(f64, f64, f64)>,
    /// The torque the motor applied at the last instant.
    pub applied: f64,
    /// The last measurement and the torque the controller asked for with it.
    pub measured: Option<State>,
    pub desired: f64,
}

impl Instruments {
    pub fn new() -> Self {
        Self {
            history: Vec::new(),
            oldest: 0,
            last_angles: None,
            filtered: [0.0; 2],
            low_pass: None,
            applied: 0.0,
            measured: None,
            desired: 0.0,
        }
    }

    /// The measurement (period `period` seconds) of true state `x`: delayed,
    /// quantized, noisy, speeds measured or estimated. `z` is the instant's draws of
    /// the sensor's channel (`gaussians(hw.seed, k, Channel::Sensor)` at instant `k`),
    /// used where the sensor has noise.
    #[inline(always)]
    pub fn measure(&mut self, hw: &Hardware, period: f64, x: State, z: [f64; 4]) -> State {
        let s = &hw.sensor;
        // Transport delay: the state of `delay_periods` instants ago; before the run
        // has that much history, the oldest (the sensor read the start at rest there).
        let seen = self.delayed(x, s.delay_periods as usize + 1);
        let z = if s.noise == [0.0; 4] { [0.0; 4] } else { z };
        let read = |q: f64| quantize(q, s.encoder_counts);
        let q1 = read(seen.q1) + s.noise[0] * z[0];
        let q2 = read(seen.q2) + s.noise[1] * z[1];
        let [dq1, dq2] = match s.speed {
            SpeedSource::Measured => [seen.dq1, seen.dq2],
            SpeedSource::Difference => {
                let raw = match self.last_angles {
                    Some([p1, p2]) => [(q1 - p1) / period, (q2 - p2) / period],
                    None => [0.0; 2],
                };
                self.last_angles = Some([q1, q2]);
                if s.speed_cutoff > 0.0 && self.measured.is_some() {
                    // First-order low-pass, discretized exactly for a sample-and-hold;
                    // its gain is computed once for the period and cut-off.
                    let a = match self.low_pass {
                        Some((p, c, a)) if p == period && c == s.speed_cutoff => a,
                        _ => {
                            let a = 1.0 - crate::math::exp(-std::f64::consts::TAU * s.speed_cutoff * period);
                            self.low_pass = Some((period, s.speed_cutoff, a));
                            a
                        }
                    };
                    self.filtered = [0, 1].map(|i| self.filtered[i] + a * (raw[i] - self.filtered[i]));
                } else {
                    self.filtered = raw;
                }
                self.filtered
            }
        };
        let m = State::new(q1, dq1 + s.noise[2] * z[2], q2, dq2 + s.noise[3] * z[3]);
        self.measured = Some(m);
        m
    }

    /// Keeps `x` as the newest of the last `kept` true states and gives the oldest of
    /// them.
    #[inline(always)]
    fn delayed(&mut self, x: State, kept: usize) -> State {
        let h = &mut self.history;
        if h.len() == kept {
            // Full: the newest takes the oldest's place, and the next is the oldest now.
            h[self.oldest] = x;
            self.oldest = if self.oldest + 1 == kept { 0 } else { self.oldest + 1 };
        } else {
            // Filling, or the delay changed: oldest first again, then at most `kept`.
            h.rotate_left(self.oldest);
            self.oldest = 0;
            h.push(x);
            let excess = h.len().saturating_sub(kept);
            h.drain(..excess);
        }
        h.get(self.oldest).copied().unwrap_or(x)
    }

    /// The torque the motor applies when asked for `desired`: its response, then its
    /// noise, then the saturation at `limit`, in that order. `z` is the instant's first
    /// draw of the torque's channel (`gaussians(hw.seed, k, Channel::Torque)[0]` at
    /// instant `k`), used where the motor has noise.
    #[inline(always)]
    pub fn actuate(&mut self, hw: &Hardware, desired: f64, limit: Option<f64>, z: f64) -> f64 {
        let m = &hw.motor;
        let mut u = if m.response == 1.0 {
            desired
        } else {
            self.applied + m.response * (desired - self.applied)
        };
        if m.torque_noise != 0.0 {
            u += m.torque_noise * z;
        }
        if let Some(limit) = limit {
            u = u.clamp(-limit, limit);
        }
        self.desired = desired;
        self.applied = u;
        u
    }
}

/// An angle read by an encoder of `counts` per revolution, to the nearest count
/// (0: exact).
#[inline(always)]
pub(crate) fn quantize(q: f64, counts: u32) -> f64 {
    if counts == 0 {
        return q;
    }
    let step = std::f64::consts::TAU / f64::from(counts);
    (q / step).round() * step
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::noise::{Channel, gaussians};

    #[test]
    fn an_encoder_reads_to_the_nearest_count() {
        // 4096 counts: a count is 2 pi / 4096 = 1.5339808e-3 rad.
        let step = std::f64::consts::TAU / 4096.0;
        assert_eq!(quantize(0.1, 4096), 65.0 * step); // 0.1 / step = 65.19
        assert_eq!(quantize(-0.1, 4096), -65.0 * step);
        assert_eq!(quantize(0.5 * step + 1e-12, 4096), step);
        assert_eq!(quantize(0.1, 0), 0.1);
    }

    #[test]
    fn the_delay_and_the_difference_work_as_computed_by_hand() {
        let hw = Hardware {
            sensor: Sensor {
                encoder_counts: 1000,
                speed: SpeedSource::Difference,
                delay_periods: 2,
                ..Sensor::EXACT
            },
            ..Hardware::IDEAL
        };
        let mut ins = Instruments::new();
        let period = 0.01;
        let step = std::f64::consts::TAU / 1000.0;
        // q1 = 0.01 k rad: the controller sees instant k - 2 (the start until then).
        let states: Vec<State> = (0..5).map(|k| State::new(0.01 * k as f64, 1.0, 0.0, 0.0)).collect();
        let seen: Vec<State> = (0..5)
            .map(|k| ins.measure(&hw, period, states[k as usize], [0.0; 4]))
            .collect();
        // Instants 0, 1, 2 read q1 = 0; instant 3 reads 0.01 (1.59 counts: 2 counts),
        // instant 4 reads 0.02 (3.18 counts: 3 counts).
        let q: Vec<f64> = seen.iter().map(|m| m.q1).collect();
        assert_eq!(q, vec![0.0, 0.0, 0.0, 2.0 * step, 3.0 * step]);
        // The difference over one period: 0 until the angle moves.
        let dq: Vec<f64> = seen.iter().map(|m| m.dq1).collect();
        let expected = [0.0, 0.0, 0.0, 2.0 * step / period, step / period];
        for (got, want) in dq.iter().zip(expected) {
            // (3 - 2) counts, subtracted in radians: exact to an ulp of the angle.
            assert!((got - want).abs() < 1e-12, "{dq:?} vs {expected:?}");
        }
    }

    #[test]
    fn the_delay_keeps_the_newest_states_when_it_changes_mid_run() {
        // The ring against a queue that keeps the newest `delay + 1` states, oldest
        // first, while the delay grows and shrinks.
        let mut ins = Instruments::new();
        let mut queue = std::collections::VecDeque::new();
        let delays = [2, 2, 2, 2, 2, 5, 5, 5, 5, 5, 5, 5, 5, 1, 1, 1, 0, 0, 3, 3, 3, 3, 3, 3];
        for (k, delay) in delays.into_iter().enumerate() {
            let x = State::new(k as f64, 0.0, 0.0, 0.0);
            queue.push_back(x);
            while queue.len() > delay + 1 {
                queue.pop_front();
            }
            assert_eq!(ins.delayed(x, delay + 1), queue[0], "instant {k}, delay {delay}");
        }
    }

    #[test]
    fn the_motor_responds_then_takes_its_noise_then_saturates() {
        let hw = Hardware {
            motor: Motor {
                response: 0.5,
                torque_noise: 0.0,
            },
            ..Hardware::IDEAL
        };
        let mut ins = Instruments::new();
        // The draw is not used: the motor has no noise.
        assert_eq!(ins.actuate(&hw, 4.0, Some(3.0), 0.7), 2.0);
        assert_eq!(ins.actuate(&hw, 4.0, Some(3.0), 0.7), 3.0);
        // From the saturated 3, half way to 4 is 3.5, saturated to 3 again.
        assert_eq!(ins.actuate(&hw, 4.0, Some(3.0), 0.7), 3.0);
        let noisy = Hardware {
            motor: Motor {
                response: 1.0,
                torque_noise: 0.2,
            },
            seed: 5,
            ..Hardware::IDEAL
        };
        let mut ins = Instruments::new();
        let z = gaussians(5, 9, Channel::Torque)[0];
        assert_eq!(ins.actuate(&noisy, 1.0, None, z), 1.0 + 0.2 * z);
    }

    #[test]
    fn a_pulse_is_gaussian_in_time() {
        let p = Pulse {
            joint: Joint::Elbow,
            t: 2.0,
            width: 0.1,
            amplitude: 3.0,
        };
        assert_eq!(p.torque(2.0), 3.0);
        // (2.1 - 2) / 0.1 is 1 to an ulp or two.
        assert!((p.torque(2.1) - 3.0 * (-0.5f64).exp()).abs() < 1e-14);
        assert_eq!(p.torque(3.0), 0.0);
        assert_eq!(pulse_torques(&[p], 2.0), [0.0, 3.0]);
    }
}
