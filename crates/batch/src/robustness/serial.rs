//! A protocol's runs one after another on the calling thread, each driven by a
//! controller the caller builds for its setup: a law from outside the library (a
//! Python callable, which must be called on one thread) runs in the very loop and
//! under the very judge that [`Engine::run_cpu`] gives the supervisor.

use super::{Engine, Judge, RobustnessError, RunRecord, RunSpec};
use pendubot_core::control::Controller;
use pendubot_core::scenario::Setup;
use pendubot_core::sim::Simulation;

impl Engine {
    /// The runs `specs` (some of [`Engine::specs`]) in order on this thread, each by
    /// the controller `make` builds for its setup; `check` sees the simulation after
    /// every step and may end everything with an error (the controller failed, a
    /// signal came); `progress` gets each run's record as it finishes and may end it
    /// too. Each run is judged as [`Engine::run_cpu`] judges it.
    pub fn run_serial_with<C: Controller, E: From<RobustnessError>>(
        &self,
        specs: &[RunSpec],
        make: &mut dyn FnMut(&RunSpec, &Setup) -> Result<C, E>,
        check: &mut dyn FnMut(&Simulation<C>) -> Result<(), E>,
        progress: &mut dyn FnMut(&RunRecord) -> Result<(), E>,
    ) -> Result<Vec<RunRecord>, E> {
        let protocol = self.protocol();
        let mut records = Vec::with_capacity(specs.len());
        for &spec in specs {
            let setup = self.setup(&spec)?;
            let mut sim = setup.simulation_with(make(&spec, &setup)?);
            check(&sim)?;
            let mut judge = Judge::new(protocol.success);
            let mut done = judge.observe(sim.time(), &sim.state());
            let mut diverged = false;
            for _ in 0..protocol.steps() {
                if done {
                    break;
                }
                let stepped = sim.step();
                check(&sim)?;
                if stepped.is_err() {
                    diverged = true;
                    done = true;
                } else if judge.observe(sim.time(), &sim.state()) {
                    done = true;
                }
            }
            let record = RunRecord {
                spec,
                success: judge.success(diverged),
                swing_up_time: judge.first_inside,
                peak_torque: sim.peak_tau(),
            };
            progress(&record)?;
            records.push(record);
        }
        Ok(records)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robustness::Protocol;
    use pendubot_core::scenario::Scenario;

    #[test]
    fn the_supervisor_run_serially_scores_every_run_as_the_parallel_engine_does() {
        let protocol = Protocol::load("dfki-v1").expect("protocol");
        let scenario = Scenario::preset("dfki-pendubot").expect("preset");
        let engine = Engine::new(protocol, &scenario, 0).expect("engine");
        // Every 24th run: each criterion, several levels, both outcomes.
        let specs: Vec<RunSpec> = engine.specs().into_iter().step_by(24).collect();
        let parallel = engine.run_cpu_specs(&specs, &mut |_| Ok(())).expect("parallel");
        let mut seen = 0;
        let serial = engine
            .run_serial_with::<_, RobustnessError>(
                &specs,
                &mut |_, setup| Ok(setup.supervisor.clone()),
                &mut |_| Ok(()),
                &mut |_| {
                    seen += 1;
                    Ok(())
                },
            )
            .expect("serial");
        assert_eq!(serial, parallel);
        assert_eq!(seen, specs.len());
        assert!(serial.iter().any(|r| r.success) && serial.iter().any(|r| !r.success));
    }
}
