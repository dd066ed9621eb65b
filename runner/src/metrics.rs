//! The study's headline metrics, computed from the recorded samples t_0 ..= t_N.
//!
//! The definitions follow `study/cfabc_study/study.py` so a sweep over the
//! native runner and the fmpy study report the same numbers: RMS over every
//! sample including t_0, and the heave error averaged over the samples with
//! t >= t_N - 5 s.

use crate::fmu::Fmu;

/// Outputs whose RMS is reported.
pub const RMS_SIGNALS: [&str; 3] = ["body.az", "body.pitchAcc", "body.rollAcc"];
/// The plant's heave output.
pub const HEAVE: &str = "body.z";
/// The controller's heave reference; the error is taken against 0 without it.
pub const HEAVE_REFERENCE: &str = "heave.reference";
/// Length of the final window of the mean heave error, in s.
pub const HEAVE_WINDOW: f64 = 5.0;

const DEFLECTION: (&str, &str) = ("suspension[", "].deflection");
const FORCE: (&str, &str) = ("actuator[", "].force");

/// The station number of `suspension[i].deflection`-like names.
fn station(name: &str, (prefix, suffix): (&str, &str)) -> Option<u32> {
    name.strip_prefix(prefix)?.strip_suffix(suffix)?.parse().ok()
}

fn stations<'a>(outputs: impl Iterator<Item = &'a str>, pattern: (&str, &str)) -> Vec<String> {
    let mut found: Vec<(u32, String)> = outputs
        .filter_map(|v| station(v, pattern).map(|i| (i, v.to_owned())))
        .collect();
    found.sort();
    found.dedup();
    found.into_iter().map(|(_, n)| n).collect()
}

/// Every output the metrics read, whichever FMU has it.
pub fn signal_names(fmus: [&Fmu; 2]) -> Vec<String> {
    let names: Vec<&str> = fmus.iter().flat_map(|f| f.outputs()).map(|v| v.name.as_str()).collect();
    signal_names_from(names.into_iter())
}

/// Every output the metrics read, among the output names given.
pub fn signal_names_from<'a>(outputs: impl Iterator<Item = &'a str> + Clone) -> Vec<String> {
    let mut names: Vec<String> = RMS_SIGNALS.iter().map(|s| s.to_string()).collect();
    names.push(HEAVE.into());
    names.push(HEAVE_REFERENCE.into());
    names.extend(stations(outputs.clone(), DEFLECTION));
    names.extend(stations(outputs, FORCE));
    names
}

/// Metric values; a metric whose signals neither FMU outputs is absent (None / empty).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Metrics {
    /// RMS of each of [`RMS_SIGNALS`] that is present.
    pub rms: Vec<(String, f64)>,
    /// max |suspension[i].deflection| per station.
    pub max_abs_deflection: Vec<(String, f64)>,
    /// max |actuator[i].force| per station.
    pub peak_abs_actuator_force: Vec<(String, f64)>,
    /// Mean of body.z - heave.reference over the final window.
    pub mean_heave_error: Option<f64>,
    /// The reference used: `Some("heave.reference")`, or None for zero.
    pub heave_reference: Option<String>,
    /// The window actually used: 5 s, or the whole run if shorter.
    pub heave_window: f64,
}

pub fn rms(x: &[f64]) -> f64 {
    if x.is_empty() {
        return f64::NAN;
    }
    (x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64).sqrt()
}

pub fn max_abs(x: &[f64]) -> f64 {
    // fold with f64::max would skip NaN; a NaN sample must show in the metric.
    x.iter().fold(f64::NEG_INFINITY, |m, v| {
        if v.is_nan() || m.is_nan() {
            f64::NAN
        } else {
            m.max(v.abs())
        }
    })
}

/// Largest of the per-station values (NaN if any is NaN, None if there are none).
pub fn overall(values: &[(String, f64)]) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    let v: Vec<f64> = values.iter().map(|(_, x)| *x).collect();
    Some(max_abs(&v))
}

impl Metrics {
    /// `signals` are the recorded samples of the metric outputs that are present
    /// (see [`signal_names`]), stations in ascending order.
    pub fn compute(time: &[f64], signals: &[(&str, &[f64])]) -> Metrics {
        let signal = |name: &str| signals.iter().find(|(n, _)| *n == name).map(|(_, x)| *x);
        let per_station = |pattern| {
            signals
                .iter()
                .filter(|(n, _)| station(n, pattern).is_some())
                .map(|(n, x)| (n.to_string(), max_abs(x)))
                .collect::<Vec<_>>()
        };
        let mut m = Metrics {
            rms: RMS_SIGNALS
                .iter()
                .filter_map(|&n| signal(n).map(|x| (n.to_owned(), rms(x))))
                .collect(),
            max_abs_deflection: per_station(DEFLECTION),
            peak_abs_actuator_force: per_station(FORCE),
            ..Metrics::default()
        };
        let last = time.last().copied().unwrap_or(0.0);
        m.heave_window = HEAVE_WINDOW.min(last);
        if let Some(z) = signal(HEAVE) {
            let reference = signal(HEAVE_REFERENCE);
            m.heave_reference = reference.map(|_| HEAVE_REFERENCE.to_owned());
            // Same selection as the study's mean_over_last (t >= t_end - window - 1e-9).
            let from = last - HEAVE_WINDOW - 1e-9;
            let (mut sum, mut n) = (0.0, 0usize);
            for (k, &t) in time.iter().enumerate() {
                if t >= from {
                    sum += z[k] - reference.map_or(0.0, |r| r[k]);
                    n += 1;
                }
            }
            m.mean_heave_error = (n > 0).then(|| sum / n as f64);
        }
        m
    }

    /// The largest max |deflection| over all stations.
    pub fn max_deflection(&self) -> Option<f64> {
        overall(&self.max_abs_deflection)
    }

    /// The largest peak |force| over all actuators.
    pub fn peak_force(&self) -> Option<f64> {
        overall(&self.peak_abs_actuator_force)
    }

    pub fn rms_of(&self, name: &str) -> Option<f64> {
        self.rms.iter().find(|(n, _)| n == name).map(|(_, v)| *v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn station_names() {
        assert_eq!(station("suspension[3].deflection", DEFLECTION), Some(3));
        assert_eq!(station("suspension[x].deflection", DEFLECTION), None);
        assert_eq!(station("actuator[12].force", FORCE), Some(12));
        assert_eq!(station("actuator[1].forceDemand", FORCE), None);
    }

    #[test]
    fn rms_and_max() {
        assert_eq!(rms(&[3.0, -3.0]), 3.0);
        assert!(rms(&[]).is_nan());
        assert_eq!(max_abs(&[1.0, -4.0, 2.0]), 4.0);
        assert!(max_abs(&[1.0, f64::NAN, 2.0]).is_nan());
    }

    #[test]
    fn heave_error_over_the_last_window() {
        let time: Vec<f64> = (0..=100).map(|n| n as f64 * 0.1).collect();
        let z: Vec<f64> = time.iter().map(|&t| if t >= 5.0 { 1.0 } else { 100.0 }).collect();
        let r = vec![0.25; time.len()];
        let m = Metrics::compute(&time, &[(HEAVE, z.as_slice()), (HEAVE_REFERENCE, r.as_slice())]);
        assert_eq!(m.mean_heave_error, Some(0.75));
        assert_eq!(m.heave_reference.as_deref(), Some(HEAVE_REFERENCE));
        assert_eq!(m.heave_window, 5.0);
        assert!(m.rms.is_empty() && m.max_deflection().is_none());
    }
}
