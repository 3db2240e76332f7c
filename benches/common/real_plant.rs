//! The benches' real plant: book-sim with every effect of a real plant on.

use pendubot_core::scenario::Scenario;

/// Every effect of a real plant at once: a plant unlike the controller's model (link 2
/// 5% heavier, a rotor, viscous and Coulomb friction), 500 Hz control through
/// 4096-count encoders with low-passed differenced speeds, noise on every channel and
/// two periods of delay, a lagging, noisy, saturating motor, two kicks, re-engaging.
const REAL_PLANT: [&str; 22] = [
    "plant.scale.theta5=1.05",
    "plant.rotor_inertia=1e-5",
    "plant.gear_ratio=6",
    "friction.shoulder=0.001",
    "friction.elbow=0.001",
    "friction.coulomb_shoulder=0.002",
    "friction.coulomb_elbow=0.001",
    "sim.control_period=0.002",
    "sensor.encoder_counts=4096",
    "sensor.speed=difference",
    "sensor.speed_cutoff=50",
    "sensor.noise_q1=0.0005",
    "sensor.noise_q2=0.0005",
    "sensor.noise_dq1=0.01",
    "sensor.noise_dq2=0.01",
    "sensor.delay=0.004",
    "actuator.response=0.8",
    "actuator.torque_noise=0.02",
    "actuator.torque_limit=2.5",
    "disturbance.pulse=[{ joint = \"elbow\", t = 2, width = 0.05, amplitude = 0.2 }, \
     { joint = \"shoulder\", t = 3, width = 0.02, amplitude = -0.3 }]",
    "switch.reswing=true",
    "plant.seed=1",
];

/// book-sim with every effect on.
pub fn real_plant() -> Scenario {
    let mut scenario = Scenario::preset("book-sim").expect("preset");
    for key in REAL_PLANT {
        scenario.set(key).expect("a valid key");
    }
    scenario
}
