//! The cells' setups, batch by batch, from one validated setup.

use std::collections::HashMap;
use std::ops::Range;

use rayon::prelude::*;

use super::{BatchError, MapSpec};
use pendubot_core::scenario::{Scenario, Setup};

/// Builds the setups of a map's cells from one validated [`Setup`], a batch of cells
/// at a time (a whole 4096 x 4096 map of setups would take gigabytes). A swept key that
/// the setup holds as it is (the initial state, the gains, friction, the box, the
/// torque limit) is patched into a copy ([`Setup::patch`]): a gain map solves the
/// Riccati equation once. A key that changes what the setup derives (the parameters,
/// the balancer's weights, the step) takes one `setup()` per distinct value, kept while
/// the map needs it.
pub struct CellSetups<'a> {
    scenario: &'a Scenario,
    spec: &'a MapSpec,
    base: Setup,
    /// Whether the x and the y key need a new `setup()` per value.
    rebuild: [bool; 2],
    /// Setups by the indices along the rebuilt axes (0 along the others).
    cache: HashMap<(usize, usize), Setup>,
    setups_built: usize,
}

impl<'a> CellSetups<'a> {
    /// Validates the map and its scenario, and the four corner cells (a swept key's
    /// range is checked by [`MapSpec::validate`], what depends on several keys here).
    pub fn new(scenario: &'a Scenario, spec: &'a MapSpec) -> Result<Self, BatchError> {
        spec.validate()?;
        let mut base = scenario.setup()?;
        base.duration = spec.duration;
        let rebuild = [(&spec.x, spec.width), (&spec.y, spec.height)]
            .map(|(axis, n)| !base.clone().patch(axis.key, axis.value(0, n)));
        let mut cells = CellSetups {
            scenario,
            spec,
            base,
            rebuild,
            cache: HashMap::new(),
            setups_built: 1,
        };
        let (w, h) = (spec.width, spec.height);
        let corners = [(0, 0), (w - 1, 0), (0, h - 1), (w - 1, h - 1)];
        cells.build(corners.iter().map(|&(ix, iy)| cells.cache_key(ix, iy)).collect())?;
        Ok(cells)
    }

    /// How many times `Scenario::setup` ran (each solves the Riccati equation of a
    /// Riccati balancer): 1 for a map over patched keys.
    pub fn setups_built(&self) -> usize {
        self.setups_built
    }

    fn cache_key(&self, ix: usize, iy: usize) -> (usize, usize) {
        (
            if self.rebuild[0] { ix } else { 0 },
            if self.rebuild[1] { iy } else { 0 },
        )
    }

    /// The setup of the scenario with the rebuilt axes' values of cell `(ix, iy)`.
    fn rebuilt(&self, ix: usize, iy: usize) -> Result<Setup, BatchError> {
        let spec = self.spec;
        let mut s = self.scenario.clone();
        for (rebuild, axis, n, i) in [
            (self.rebuild[0], &spec.x, spec.width, ix),
            (self.rebuild[1], &spec.y, spec.height, iy),
        ] {
            if rebuild {
                let v = axis.value(i, n);
                s.set_number(axis.key, v).map_err(|e| BatchError::Cell {
                    ix,
                    iy,
                    message: format!("{} = {v}: {e}", axis.key),
                })?;
            }
        }
        let mut setup = s.setup().map_err(|e| BatchError::Cell {
            ix,
            iy,
            message: e.to_string(),
        })?;
        setup.duration = spec.duration;
        Ok(setup)
    }

    /// Builds the missing setups among `keys`, in parallel.
    fn build(&mut self, mut keys: Vec<(usize, usize)>) -> Result<(), BatchError> {
        if self.rebuild == [false, false] {
            return Ok(());
        }
        keys.sort_unstable();
        keys.dedup();
        keys.retain(|k| !self.cache.contains_key(k));
        let this = &*self;
        let built = keys
            .par_iter()
            .map(|&(ix, iy)| Ok(((ix, iy), this.rebuilt(ix, iy)?)))
            .collect::<Result<Vec<_>, BatchError>>()?;
        self.setups_built += built.len();
        self.cache.extend(built);
        Ok(())
    }

    /// The setups of the cells `range` (row-major indices), in parallel.
    pub fn setups(&mut self, range: Range<usize>) -> Result<Vec<Setup>, BatchError> {
        if self.rebuild == [true, true] {
            // Every cell is its own setup: keep none beyond the batch.
            self.cache.clear();
        }
        let keys = range
            .clone()
            .map(|i| {
                let (ix, iy) = self.spec.cell_xy(i);
                self.cache_key(ix, iy)
            })
            .collect();
        self.build(keys)?;
        let this = &*self;
        range.into_par_iter().map(|i| this.cell(i)).collect()
    }

    fn cell(&self, i: usize) -> Result<Setup, BatchError> {
        let spec = self.spec;
        let (ix, iy) = spec.cell_xy(i);
        let mut setup = if self.rebuild == [false, false] {
            self.base.clone()
        } else {
            let key = self.cache_key(ix, iy);
            self.cache.get(&key).cloned().ok_or_else(|| BatchError::Cell {
                ix,
                iy,
                message: "its setup was not built".to_string(),
            })?
        };
        for (rebuild, axis, n, j) in [
            (self.rebuild[0], &spec.x, spec.width, ix),
            (self.rebuild[1], &spec.y, spec.height, iy),
        ] {
            if !rebuild {
                setup.patch(axis.key, axis.value(j, n));
            }
        }
        Ok(setup)
    }
}
