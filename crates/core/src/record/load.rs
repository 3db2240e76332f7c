//! Reading a record: the DFKI platform's measured-data CSV or our own `simulate --csv`,
//! plain or gzip-compressed, into samples in our coordinates.

use std::f64::consts::FRAC_PI_2;
use std::io::Read;
use std::path::Path;

use thiserror::Error;

use super::{Record, RecordSample};
use crate::model::State;

/// The layouts a record may have.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// The DFKI platform's measured data: `time, pos_meas1, pos_meas2, vel_meas1,
    /// vel_meas2, ..., tau_con1, ..., tau_meas1, ...`, q1 from hanging.
    Platform,
    /// Our own `simulate --csv`: `t, q1, dq1, q2, dq2, tau, ...`, with the measured
    /// state where the sensors are not exact.
    Simulation,
}

impl Format {
    /// The name the reports use.
    pub fn name(self) -> &'static str {
        match self {
            Self::Platform => "platform",
            Self::Simulation => "simulation",
        }
    }
}

/// The platform's columns a record must have.
const PLATFORM_COLUMNS: [&str; 7] = [
    "time",
    "pos_meas1",
    "pos_meas2",
    "vel_meas1",
    "vel_meas2",
    "tau_con1",
    "tau_meas1",
];

/// The platform's elbow torque, where a record has it.
const PLATFORM_ELBOW: &str = "tau_con2";

/// Our own trace's columns a record must have.
const SIMULATION_COLUMNS: [&str; 6] = ["t", "q1", "dq1", "q2", "dq2", "tau"];

/// The measured state and the commanded torque of a `simulate --csv` with hardware.
const SIMULATION_MEASURED: [&str; 5] = [
    "q1_measured",
    "dq1_measured",
    "q2_measured",
    "dq2_measured",
    "tau_desired",
];

/// Why a record cannot be read.
#[derive(Debug, Error)]
pub enum RecordError {
    /// The file cannot be read.
    #[error("{origin}: cannot read it: {source}")]
    Io {
        /// The file.
        origin: String,
        /// What went wrong.
        source: std::io::Error,
    },
    /// The header has neither layout.
    #[error(
        "{origin}, line 1: a record needs the platform's columns ({}) or those of `pendubot simulate --csv` ({}); this header lacks {missing}",
        PLATFORM_COLUMNS.join(", "),
        SIMULATION_COLUMNS.join(", ")
    )]
    Columns {
        /// The file.
        origin: String,
        /// The columns missing from the layout the header comes closest to.
        missing: String,
    },
    /// A row that is not numbers where numbers belong.
    #[error("{origin}, line {line}: {what}")]
    Row {
        /// The file.
        origin: String,
        /// The line, counting the header as 1.
        line: usize,
        /// What is wrong there.
        what: String,
    },
    /// A time that does not come after the one before.
    #[error(
        "{origin}, line {line}: the time {t} s does not come after {previous} s on the line before; a record's clock must increase at every row"
    )]
    Clock {
        /// The file.
        origin: String,
        /// The line.
        line: usize,
        /// Its time, s.
        t: f64,
        /// The time before, s.
        previous: f64,
    },
    /// Fewer than two samples.
    #[error("{origin}: a record needs at least two rows of samples, this one has {rows}")]
    Short {
        /// The file.
        origin: String,
        /// Its rows.
        rows: usize,
    },
}

impl Record {
    /// Reads the record at `path`, gzip-compressed or not (told by its first bytes).
    pub fn load(path: &Path) -> Result<Record, RecordError> {
        let origin = path.display().to_string();
        let io = |source| RecordError::Io {
            origin: origin.clone(),
            source,
        };
        let bytes = std::fs::read(path).map_err(io)?;
        let text = if bytes.starts_with(&[0x1f, 0x8b]) {
            let mut text = String::new();
            flate2::read::MultiGzDecoder::new(bytes.as_slice())
                .read_to_string(&mut text)
                .map_err(io)?;
            text
        } else {
            String::from_utf8(bytes).map_err(|e| io(std::io::Error::new(std::io::ErrorKind::InvalidData, e)))?
        };
        Record::parse(&text, &origin)
    }

    /// Reads a record from its text; `origin` names it in messages.
    ///
    /// The platform's q1 is measured from hanging: ours is theirs less pi/2 (q2, the
    /// speeds and the torque are the same in both). Each platform row's torques are
    /// those applied from its time to the next row's. A row of `simulate --csv` reports
    /// the torque applied over the step that ended at its time, and (with hardware) the
    /// measurement made at that step's start: the loader moves both to that start, so
    /// that a trace written at the control instants (`--every` the steps of a control
    /// period) reads as the platform's does; its last row, whose torque is unknown,
    /// is left out.
    pub fn parse(text: &str, origin: &str) -> Result<Record, RecordError> {
        let mut lines = text.lines().enumerate().map(|(i, l)| (i + 1, l));
        let header: Vec<&str> = match lines.next() {
            Some((_, h)) => h.trim().split(',').map(str::trim).collect(),
            None => Vec::new(),
        };
        let find = |name: &str| header.iter().position(|h| *h == name);
        let missing = |names: &[&str]| -> Vec<String> {
            names
                .iter()
                .filter(|n| find(n).is_none())
                .map(|n| (*n).to_string())
                .collect()
        };
        let (format, columns) = {
            let platform = missing(&PLATFORM_COLUMNS);
            let simulation = missing(&SIMULATION_COLUMNS);
            if platform.is_empty() {
                let mut c = PLATFORM_COLUMNS.to_vec();
                if find(PLATFORM_ELBOW).is_some() {
                    c.push(PLATFORM_ELBOW);
                }
                (Format::Platform, c)
            } else if simulation.is_empty() {
                let mut c = SIMULATION_COLUMNS.to_vec();
                if missing(&SIMULATION_MEASURED).is_empty() {
                    c.extend(SIMULATION_MEASURED);
                }
                (Format::Simulation, c)
            } else {
                let closer = if platform.len() <= simulation.len() {
                    platform
                } else {
                    simulation
                };
                return Err(RecordError::Columns {
                    origin: origin.to_string(),
                    missing: closer.join(", "),
                });
            }
        };
        let index: Vec<usize> = columns.iter().filter_map(|c| find(c)).collect();
        let mut rows: Vec<(usize, Vec<f64>)> = Vec::new();
        for (line, text) in lines {
            if text.trim().is_empty() {
                continue;
            }
            let fields: Vec<&str> = text.split(',').map(str::trim).collect();
            if fields.len() != header.len() {
                return Err(RecordError::Row {
                    origin: origin.to_string(),
                    line,
                    what: format!("{} fields where the header has {}", fields.len(), header.len()),
                });
            }
            let mut values = Vec::with_capacity(index.len());
            for (&i, name) in index.iter().zip(&columns) {
                let v = fields[i]
                    .parse::<f64>()
                    .ok()
                    .filter(|v| v.is_finite())
                    .ok_or_else(|| RecordError::Row {
                        origin: origin.to_string(),
                        line,
                        what: format!("{name} is '{}', not a finite number", fields[i]),
                    })?;
                values.push(v);
            }
            if let Some((_, before)) = rows.last()
                && values[0] <= before[0]
            {
                return Err(RecordError::Clock {
                    origin: origin.to_string(),
                    line,
                    t: values[0],
                    previous: before[0],
                });
            }
            rows.push((line, values));
        }
        let samples: Vec<RecordSample> = match format {
            Format::Platform => rows
                .iter()
                .map(|(_, v)| RecordSample {
                    t: v[0],
                    state: State::new(v[1] - FRAC_PI_2, v[3], v[2], v[4]),
                    tau_commanded: v[5],
                    tau_measured: v[6],
                    tau_elbow: v.get(7).copied().unwrap_or(0.0),
                })
                .collect(),
            Format::Simulation => rows
                .windows(2)
                .map(|pair| {
                    let (now, next) = (&pair[0].1, &pair[1].1);
                    let (state, commanded) = if next.len() > 6 {
                        (State::new(next[6], next[7], next[8], next[9]), next[10])
                    } else {
                        (State::new(now[1], now[2], now[3], now[4]), next[5])
                    };
                    RecordSample {
                        t: now[0],
                        state,
                        tau_measured: next[5],
                        tau_commanded: commanded,
                        tau_elbow: 0.0,
                    }
                })
                .collect(),
        };
        if samples.len() < 2 {
            return Err(RecordError::Short {
                origin: origin.to_string(),
                rows: rows.len(),
            });
        }
        Ok(Record {
            origin: origin.to_string(),
            format,
            samples,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const PLATFORM: &str = "time,pos_meas1,pos_meas2,vel_meas1,vel_meas2,pos_filt1,pos_filt2,vel_filt1,vel_filt2,tau_con1,tau_con2,tau_fric1,tau_fric2,tau_meas1,tau_meas2
0.0,0.0,0.1,0.5,-0.5,0,0,0,0,1.5,0,0,0,1.25,0
0.0025,3.141592653589793,-0.2,1.0,2.0,0,0,0,0,-1.0,0,0,0,-0.75,0
0.0051,1.0,0.0,0.0,0.0,0,0,0,0,0.0,0,0,0,0.0,0
";

    #[test]
    fn the_platform_hangs_at_zero_and_ours_at_minus_pi_over_two() {
        let r = Record::parse(PLATFORM, "p.csv").unwrap();
        assert_eq!(r.format, Format::Platform);
        assert_eq!(r.samples.len(), 3);
        let s = r.samples[0];
        // Hanging there (q1 = 0) is hanging here (q1 = -pi/2); q2 and the speeds agree.
        assert_eq!(s.state, State::new(-FRAC_PI_2, 0.5, 0.1, -0.5));
        assert_eq!((s.tau_commanded, s.tau_measured), (1.5, 1.25));
        // Upright there (q1 = pi) is upright here (q1 = pi/2).
        assert_eq!(r.samples[1].state.q1, FRAC_PI_2);
        // The irregular clock is kept as it is.
        assert_eq!(r.samples[2].t, 0.0051);
    }

    #[test]
    fn a_simulation_trace_moves_torque_and_measurement_to_the_step_start() {
        let text = "t,q1,dq1,q2,dq2,tau,E_minus_Etop,V,mode,q1_measured,dq1_measured,q2_measured,dq2_measured,tau_desired,tau_pulse1,tau_pulse2
0,1,2,3,4,0,0,0,swing,1,2,3,4,0,0,0
0.01,5,6,7,8,0.5,0,0,swing,1.1,2.1,3.1,4.1,0.6,0,0
0.02,9,10,11,12,0.7,0,0,swing,5.1,6.1,7.1,8.1,0.8,0,0
";
        let r = Record::parse(text, "s.csv").unwrap();
        assert_eq!(r.format, Format::Simulation);
        assert_eq!(r.samples.len(), 2);
        assert_eq!(r.samples[0].t, 0.0);
        assert_eq!(r.samples[0].state, State::new(1.1, 2.1, 3.1, 4.1));
        assert_eq!((r.samples[0].tau_measured, r.samples[0].tau_commanded), (0.5, 0.6));
        assert_eq!(r.samples[1].state, State::new(5.1, 6.1, 7.1, 8.1));
        // Without the hardware's columns: the true state, and the same torque twice.
        let ideal = "t,q1,dq1,q2,dq2,tau,E_minus_Etop,V,mode
0,1,2,3,4,0,0,0,swing
0.01,5,6,7,8,0.5,0,0,swing
0.02,9,10,11,12,0.7,0,0,swing
";
        let r = Record::parse(ideal, "s.csv").unwrap();
        assert_eq!(r.samples[1].state, State::new(5.0, 6.0, 7.0, 8.0));
        assert_eq!((r.samples[1].tau_measured, r.samples[1].tau_commanded), (0.7, 0.7));
    }

    #[test]
    fn bad_input_names_the_line() {
        let bad = PLATFORM.replace("0.0025,3.14", "0.0025,x3.14");
        let e = Record::parse(&bad, "p.csv").unwrap_err().to_string();
        assert_eq!(
            e,
            "p.csv, line 3: pos_meas1 is 'x3.141592653589793', not a finite number"
        );
        let back = PLATFORM.replace("0.0051", "0.0025");
        let e = Record::parse(&back, "p.csv").unwrap_err().to_string();
        assert_eq!(
            e,
            "p.csv, line 4: the time 0.0025 s does not come after 0.0025 s on the line before; a record's clock must increase at every row"
        );
        let short = PLATFORM.replace(",0.0,0,0,0,0.0,0\n", ",0.0\n");
        let e = Record::parse(&short, "p.csv").unwrap_err().to_string();
        assert_eq!(e, "p.csv, line 4: 10 fields where the header has 15");
        let columns = PLATFORM.replace("tau_meas1", "tau_x");
        let e = Record::parse(&columns, "p.csv").unwrap_err().to_string();
        assert!(
            e.starts_with("p.csv, line 1: a record needs the platform's columns"),
            "{e}"
        );
        assert!(e.ends_with("this header lacks tau_meas1"), "{e}");
        let one: String = PLATFORM.lines().take(2).map(|l| format!("{l}\n")).collect();
        let e = Record::parse(&one, "p.csv").unwrap_err().to_string();
        assert_eq!(e, "p.csv: a record needs at least two rows of samples, this one has 1");
    }

    #[test]
    fn a_gzip_file_reads_as_its_text() {
        use std::io::Write;
        let dir = tempfile::tempdir().unwrap();
        let plain = dir.path().join("r.csv");
        std::fs::write(&plain, PLATFORM).unwrap();
        let packed = dir.path().join("r.csv.gz");
        let mut gz = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
        gz.write_all(PLATFORM.as_bytes()).unwrap();
        std::fs::write(&packed, gz.finish().unwrap()).unwrap();
        let a = Record::load(&plain).unwrap();
        let b = Record::load(&packed).unwrap();
        assert_eq!(a.samples, b.samples);
    }
}
