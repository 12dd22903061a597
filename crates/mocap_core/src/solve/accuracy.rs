//! Scoring a solve against ground truth (the simulated suit's), the way the acceptance
//! tests and benchmarks report it: per mapped segment, the RMS angle between solved and
//! true world orientation, and the same for each segment relative to its nearest mapped
//! ancestor (the joint rotation a sensor pair actually measures).

use super::map::BodyMap;
use crate::frames::angle_between;
use crate::skeleton::Joint;
use glam::Quat;

/// Accumulates squared errors frame by frame.
#[derive(Clone, Debug, Default)]
pub struct AccuracyReport {
    segment: Vec<(String, f64, usize)>,
    relative: Vec<(String, f64, usize)>,
}

fn push(list: &mut Vec<(String, f64, usize)>, name: &str, degrees: f64) {
    match list.iter_mut().find(|(n, _, _)| n == name) {
        Some((_, s, c)) => {
            *s += degrees * degrees;
            *c += 1;
        }
        None => list.push((name.to_owned(), degrees * degrees, 1)),
    }
}

fn rmse(list: &[(String, f64, usize)]) -> Vec<(String, f32)> {
    let mut v: Vec<(String, f32)> = list
        .iter()
        .map(|(n, s, c)| (n.clone(), (s / *c as f64).sqrt() as f32))
        .collect();
    v.sort_by(|a, b| a.0.cmp(&b.0));
    v
}

impl AccuracyReport {
    /// An empty report.
    pub fn new() -> Self {
        AccuracyReport::default()
    }

    /// Adds one frame: `truth(joint)` is the true world rotation of a segment (`None` if
    /// unknown), `solved` the solved world rotations (indexed by [`Joint::index`]).
    pub fn add(
        &mut self,
        map: &BodyMap,
        truth: impl Fn(Joint) -> Option<Quat>,
        solved: &[Quat; Joint::COUNT],
    ) {
        for b in &map.bindings {
            let Some(t) = truth(b.joint) else { continue };
            let s = solved[b.joint.index()];
            push(
                &mut self.segment,
                &b.name,
                f64::from(angle_between(t, s).to_degrees()),
            );
            let mut parent = b.joint.parent();
            while let Some(p) = parent {
                if map.binding_for(p).is_some() {
                    break;
                }
                parent = p.parent();
            }
            let (Some(p), Some(parent_binding)) = (parent, parent.and_then(|p| map.binding_for(p)))
            else {
                continue;
            };
            let Some(tp) = truth(p) else { continue };
            let e = angle_between(tp.inverse() * t, solved[p.index()].inverse() * s).to_degrees();
            push(
                &mut self.relative,
                &format!("{} / {}", b.name, parent_binding.name),
                f64::from(e),
            );
        }
    }

    /// RMSE per mapped segment, degrees, sorted by name.
    pub fn segment_rmse(&self) -> Vec<(String, f32)> {
        rmse(&self.segment)
    }

    /// RMSE of each mapped segment relative to its nearest mapped ancestor, degrees.
    pub fn relative_rmse(&self) -> Vec<(String, f32)> {
        rmse(&self.relative)
    }

    /// Prints both tables and asserts every value is within its bound (for tests).
    pub fn print_and_check(
        &self,
        label: &str,
        segment_limit: f32,
        relative_limit: f32,
    ) -> Result<(), String> {
        println!("{label}: segment world orientation RMSE");
        for (n, e) in self.segment_rmse() {
            println!("  {n:<34} {e:5.2}°");
        }
        println!("{label}: relative to the nearest measured parent segment");
        for (n, e) in self.relative_rmse() {
            println!("  {n:<34} {e:5.2}°");
        }
        if self.segment.is_empty() || self.relative.is_empty() {
            return Err(format!("{label}: nothing was compared"));
        }
        for (n, e) in self.segment_rmse() {
            if e > segment_limit {
                return Err(format!(
                    "{label}: {n} segment RMSE {e:.2}° > {segment_limit}°"
                ));
            }
        }
        for (n, e) in self.relative_rmse() {
            if e > relative_limit {
                return Err(format!(
                    "{label}: {n} relative RMSE {e:.2}° > {relative_limit}°"
                ));
            }
        }
        Ok(())
    }
}
