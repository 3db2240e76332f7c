//! A cell's real plant for the GPU batch (the shader's `Plant`): the plant apart from
//! the controller's model, its rotor and Coulomb friction, the sensors, the motor, the
//! pulses and the re-engaging rule, packed in f64 (and given the shader in its float type) for the shader's general path, which
//! mirrors the core's (`src/sim/general.rs`, `src/sim/hardware.rs`).

use bytemuck::{Pod, Zeroable};

use super::BatchError;
use super::gpu64::PlantGpu64;
use pendubot_core::control::SwingUp;
use pendubot_core::scenario::Setup;
use pendubot_core::sim::{Joint, SpeedSource, is_book_loop};

use super::{MAX_GPU_DELAY_PERIODS, MAX_GPU_PULSES};

// The shader's option bits (`Plant.flags.z`).
const REAL: u32 = 1;
const SAMPLED: u32 = 2;
const EXACT: u32 = 4;
const DIFFERENCE: u32 = 8;
const SENSOR_NOISE: u32 = 16;
const LOST_RULE: u32 = 32;

/// A cell's real plant (the shader's `Plant`) in f32; all zeros for a book cell.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub(crate) struct PlantGpu {
    pub(crate) theta: [f32; 4],
    pub(crate) theta5_g_k: [f32; 4],
    pub(crate) friction: [f32; 4],
    pub(crate) mass: [f32; 4],
    pub(crate) sensor: [f32; 4],
    pub(crate) noise: [f32; 4],
    pub(crate) motor: [f32; 4],
    pub(crate) lost: [f32; 4],
    pub(crate) lost_p: [[f32; 4]; 4],
    pub(crate) flags: [u32; 4],
    pub(crate) pulses: [[f32; 4]; MAX_GPU_PULSES],
}

/// Whether a cell leaves the book's loop: the plant differs from the controller's
/// model or from the five-theta form, the hardware is not ideal, the supervisor may
/// give the arm up, or the law is Energy PFL (whose mode follows its own catch): the
/// shader's book path does neither.
pub(super) fn is_real(setup: &Setup) -> bool {
    !is_book_loop(&setup.model, &setup.control_params, &setup.hardware)
        || setup.supervisor.rule.lost.is_some()
        || matches!(setup.supervisor.swing, SwingUp::PflEnergy(_))
}

/// The real plant of a cell that [`is_real`], checked against the shader's limits.
pub(super) fn pack_plant(setup: &Setup) -> Result<PlantGpu64, BatchError> {
    let model = &setup.model;
    let hw = &setup.hardware;
    let sensor = &hw.sensor;
    if hw.pulses.len() > MAX_GPU_PULSES {
        return Err(BatchError::TooManyPulses {
            pulses: hw.pulses.len(),
        });
    }
    if sensor.delay_periods > MAX_GPU_DELAY_PERIODS {
        return Err(BatchError::DelayTooLong {
            periods: sensor.delay_periods,
        });
    }
    let [t1, t2, t3, t4, t5] = model.params.theta;
    let [a11, a12, a22] = model.rotor.added_inertia();
    // D at cos q2 = 0, in f64: the shader adds the parts in cos q2.
    let (d11, d12, d22) = (t1 + t2 + a11, t2 + a12, t2 + a22);
    let period = f64::from(setup.config.hold_steps.unwrap_or(1)) * setup.config.dt;
    let low_pass = if sensor.speed_cutoff > 0.0 {
        1.0 - (-std::f64::consts::TAU * sensor.speed_cutoff * period).exp()
    } else {
        0.0
    };
    let count = if sensor.encoder_counts > 0 {
        std::f64::consts::TAU / f64::from(sensor.encoder_counts)
    } else {
        0.0
    };
    let lost = setup.supervisor.rule.lost;
    let (lost_bounds, lost_p, lost_level) = match lost {
        Some(rule) => match rule.lyapunov {
            Some((p, level)) => (rule.bounds, columns(&p), level),
            None => (rule.bounds, [[0.0; 4]; 4], 0.0),
        },
        None => ([0.0; 4], [[0.0; 4]; 4], 0.0),
    };
    let mut options = REAL;
    let bit = |on: bool, b: u32| if on { b } else { 0 };
    options |= bit(setup.config.hold_steps.is_some() || hw.is_sampled(), SAMPLED);
    options |= bit(sensor.is_exact(), EXACT);
    options |= bit(sensor.speed == SpeedSource::Difference, DIFFERENCE);
    options |= bit(sensor.noise != [0.0; 4], SENSOR_NOISE);
    options |= bit(lost.is_some(), LOST_RULE);
    let mut pulses = [[0.0; 4]; MAX_GPU_PULSES];
    for (slot, p) in pulses.iter_mut().zip(&hw.pulses) {
        let joint = match p.joint {
            Joint::Shoulder => 0.0,
            Joint::Elbow => 1.0,
        };
        *slot = [p.t, p.width, p.amplitude, joint];
    }
    Ok(PlantGpu64 {
        theta: [t1, t2, t3, t4],
        theta5_g_k: [t5, model.params.g, model.coulomb_steepness, d22 - d12],
        friction: [model.friction[0], model.friction[1], model.coulomb[0], model.coulomb[1]],
        mass: [d11, d12, d22, d11 * d22 - d12 * d12],
        sensor: [count, low_pass, period, 0.0],
        noise: sensor.noise,
        motor: [hw.motor.response, hw.motor.torque_noise, lost_level, 0.0],
        lost: lost_bounds,
        lost_p,
        flags: [hw.seed, sensor.delay_periods, options, hw.pulses.len() as u32],
        pad_flags: [0; 4],
        pulses,
    })
}

/// A 4x4 matrix by columns.
pub(super) fn columns(p: &nalgebra::Matrix4<f64>) -> [[f64; 4]; 4] {
    let mut cols = [[0.0; 4]; 4];
    for (j, col) in cols.iter_mut().enumerate() {
        for (i, v) in col.iter_mut().enumerate() {
            *v = p[(i, j)];
        }
    }
    cols
}

#[cfg(test)]
mod tests {
    use super::*;
    use pendubot_core::scenario::Scenario;

    #[test]
    fn the_book_is_not_real_and_each_effect_is() {
        let book = Scenario::preset("book-sim").expect("preset");
        assert!(!is_real(&book.setup().expect("valid")));
        for set in [
            "plant.scale.theta5=1.1",
            "friction.coulomb_shoulder=0.01",
            "plant.rotor_inertia=1e-5",
            "sensor.noise_dq1=0.01",
            "sensor.encoder_counts=4096",
            "actuator.response=0.5",
            "switch.reswing=true",
        ] {
            let mut s = book.clone();
            s.set(set).expect(set);
            assert!(is_real(&s.setup().expect(set)), "{set}");
        }
        // Viscous friction is in the book's form: the shader's book path has it.
        let mut s = book.clone();
        s.set("friction.shoulder=0.01").expect("friction");
        assert!(!is_real(&s.setup().expect("valid")));
    }

    #[test]
    fn the_shaders_limits_are_refused_with_their_reasons() {
        let mut s = Scenario::preset("book-sim").expect("preset");
        s.set("sim.control_period=0.002").expect("period");
        s.set(&format!("sensor.delay={}", 0.002 * f64::from(MAX_GPU_DELAY_PERIODS)))
            .expect("delay");
        let plant = pack_plant(&s.setup().expect("valid")).expect("the longest delay");
        assert_eq!(plant.delay_periods(), MAX_GPU_DELAY_PERIODS);
        s.set(&format!(
            "sensor.delay={}",
            0.002 * f64::from(MAX_GPU_DELAY_PERIODS + 1)
        ))
        .expect("delay");
        let err = pack_plant(&s.setup().expect("valid")).unwrap_err().to_string();
        assert!(
            err.contains("65 control periods") && err.contains("at most 64"),
            "{err}"
        );
        let pulse = "{ joint = \"elbow\", t = 1.0, width = 0.05, amplitude = 0.1 }";
        let nine = [pulse; 9].join(", ");
        let mut s = Scenario::preset("book-sim").expect("preset");
        s.set(&format!("disturbance.pulse=[{nine}]")).expect("pulses");
        let err = pack_plant(&s.setup().expect("valid")).unwrap_err().to_string();
        assert!(err.contains("9 torque pulses") && err.contains("at most 8"), "{err}");
    }
}
