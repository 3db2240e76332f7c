//! Why a robustness score is zero, in a sentence: what the runs did, so that a 0 % is
//! read as what it is (for instance a controller that never reaches the top within the
//! horizon on the protocol's plant) rather than as a failure of the program.

use super::{Protocol, RunRecord, ScoreRule, Scores, SuccessKind};

/// Why criterion `c` scored 0, or None where it did not (or has no runs yet).
pub fn why_zero(protocol: &Protocol, records: &[RunRecord], scores: &Scores, c: usize) -> Option<String> {
    let score = scores.criteria.get(c)?;
    if score.score > 0.0 {
        return None;
    }
    let runs: Vec<&RunRecord> = records.iter().filter(|r| r.spec.criterion == c).collect();
    if runs.is_empty() {
        return None;
    }
    let reached = runs.iter().filter(|r| r.swing_up_time.is_some()).count();
    let succeeded = runs.iter().filter(|r| r.success).count();
    Some(if reached == 0 {
        format!(
            "no run reached the top (the success box) within the {} s horizon on {}'s plant",
            protocol.horizon, protocol.name
        )
    } else if succeeded == 0 && protocol.success.kind == SuccessKind::Final {
        format!(
            "{reached} of {} runs reached the top, but none was within the tolerances at the end of the {} s horizon (this protocol judges the final state only)",
            runs.len(),
            protocol.horizon
        )
    } else if protocol.criteria[c].score == ScoreRule::Majority {
        format!(
            "{succeeded} of {} runs succeeded, but at no level did more than half of the repetitions",
            runs.len()
        )
    } else {
        format!("{succeeded} of {} runs succeeded", runs.len())
    })
}

/// Why the overall score is 0: the reason every criterion shares, or each one's.
pub fn why_overall_zero(protocol: &Protocol, records: &[RunRecord], scores: &Scores) -> Option<String> {
    if scores.overall > 0.0 || scores.criteria.is_empty() {
        return None;
    }
    let reasons: Vec<Option<String>> = (0..scores.criteria.len())
        .map(|c| why_zero(protocol, records, scores, c))
        .collect();
    if reasons.iter().any(Option::is_none) {
        return None;
    }
    if records.iter().all(|r| r.swing_up_time.is_none()) {
        return Some(format!(
            "every criterion is 0: no run reached the top within the {} s horizon on {}'s plant",
            protocol.horizon, protocol.name
        ));
    }
    Some("every criterion is 0: no criterion had a run succeed by its rule".to_string())
}

#[cfg(test)]
mod tests {
    use super::super::{Protocol, RunSpec, scores};
    use super::*;

    fn record(criterion: usize, level: u32, repetition: u32, reached: bool, success: bool) -> RunRecord {
        RunRecord {
            spec: RunSpec {
                criterion,
                sweep: 0,
                level,
                value: 0.0,
                repetition,
            },
            success,
            swing_up_time: reached.then_some(1.0),
            peak_torque: 1.0,
        }
    }

    #[test]
    fn each_zero_has_its_reason_and_a_positive_score_none() {
        let v1 = Protocol::load("dfki-v1").expect("v1");
        // Model: no run reaches; torque step response (3): one of two succeeds.
        let records = vec![
            record(0, 0, 0, false, false),
            record(0, 1, 0, false, false),
            record(3, 0, 0, true, true),
            record(3, 1, 0, false, false),
        ];
        let s = scores(&v1, &records);
        let why = why_zero(&v1, &records, &s, 0).expect("model is 0");
        assert!(why.starts_with("no run reached the top"), "{why}");
        assert!(why.contains("10 s horizon on dfki-v1"), "{why}");
        assert_eq!(why_zero(&v1, &records, &s, 3), None);
        assert_eq!(why_overall_zero(&v1, &records, &s), None);
        // Velocity noise (majority): one of three repetitions at each level.
        let noisy = vec![
            record(1, 0, 0, true, true),
            record(1, 0, 1, false, false),
            record(1, 0, 2, false, false),
        ];
        let s = scores(&v1, &noisy);
        let why = why_zero(&v1, &noisy, &s, 1).expect("0");
        assert!(why.contains("more than half"), "{why}");
        // Under v2's final test: reached but not at the end.
        let v2 = Protocol::load("dfki-v2").expect("v2");
        let late = vec![record(0, 0, 0, true, false)];
        let s = scores(&v2, &late);
        let why = why_zero(&v2, &late, &s, 0).expect("0");
        assert!(why.contains("final state"), "{why}");
        // Every criterion 0 and nothing reached: the shared reason.
        let none: Vec<RunRecord> = (0..v1.criteria.len()).map(|c| record(c, 0, 0, false, false)).collect();
        let s = scores(&v1, &none);
        let why = why_overall_zero(&v1, &none, &s).expect("0");
        assert!(why.contains("no run reached the top within the 10 s horizon"), "{why}");
    }
}
