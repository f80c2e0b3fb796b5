//! Settling the fill with the plug in, until the bed stops compacting; the colour layers.

use serde::{Deserialize, Serialize};

use super::{Silo, SiloError};
use crate::error::StepError;
use crate::math::Real;

/// Interval at which the settling criterion is sampled (simulated s).
const SETTLE_CHECK_S: Real = 0.01;

/// How the fill was settled (`summary.json` `fill_settling`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FillSettling {
    /// The stopping rule with its numbers.
    pub criterion: String,
    /// The rule was met (false: stopped at `fill.max_settle_time_s`, or interrupted).
    pub settled: bool,
    /// Simulated settling time, s.
    pub settle_time_s: Real,
    /// Mass-specific background damping γ while settling, 1/s (F = −γ m v); off from the end
    /// of settling, before the plug is removed.
    pub damping_per_s: Real,
    /// Mean fill height (surface) and total bin-wall normal force over the last window.
    pub fill_height_m: Real,
    pub bin_wall_force_n: Real,
    /// Their relative changes from the window before.
    pub fill_height_change: Real,
    pub bin_wall_force_change: Real,
    /// At the end, J.
    pub mean_kinetic_energy_j: Real,
    /// Two windows have been compared, so the changes above are measured (the fill's
    /// progress, [`crate::progress::SettleProgress`]); not recorded.
    #[serde(skip)]
    pub windows_compared: bool,
}

/// The settling rule of `fill` in words.
fn settle_criterion(fill: &crate::config::FillConfig) -> String {
    format!(
        "means over consecutive {} s windows of the fill height changed by at most {} and of the bin-wall normal force by at most {}, mean kinetic energy per particle below {} J; judged from {} s, at most {} s",
        fill.settle_window_s,
        fill.settle_height_tolerance,
        fill.settle_wall_force_tolerance,
        fill.settle_kinetic_energy_j,
        fill.min_settle_time_s.min(fill.max_settle_time_s),
        fill.max_settle_time_s
    )
}

/// Mean of the last `window` samples.
fn window_mean(samples: &[Real], window: usize) -> Real {
    let last = &samples[samples.len().saturating_sub(window)..];
    last.iter().sum::<Real>() / last.len().max(1) as Real
}

/// |a − b| / max(|a|, |b|) of the means a, b of the last two windows of `window` samples (0
/// when both are 0), or `None` before there are two windows.
fn relative_change(samples: &[Real], window: usize) -> Option<Real> {
    let n = samples.len();
    if n < 2 * window {
        return None;
    }
    let last = window_mean(samples, window);
    let before = window_mean(&samples[..n - window], window);
    let scale = last.abs().max(before.abs());
    Some(if scale > 0.0 {
        (last - before).abs() / scale
    } else {
        0.0
    })
}

impl Silo {
    /// Runs with the plug in until the bed has stopped compacting: the means of the fill
    /// height and of the bin walls' normal force over the last `fill.settle_window_s` differ
    /// from those over the window before by less than their tolerances, and the mean kinetic
    /// energy per particle is below `fill.settle_kinetic_energy_j`; judged from
    /// `fill.min_settle_time_s`, given up at `fill.max_settle_time_s`, or stopped when asked
    /// ([`crate::interrupt`], checked before every step). `fill.settle_damping_per_s` damps
    /// every particle meanwhile and is off when this returns. The result is in
    /// [`Silo::settling`].
    pub fn settle(
        &mut self,
        progress: &mut impl FnMut(Real, &FillSettling),
    ) -> Result<(), SiloError> {
        let fill = self.config.fill.clone();
        let dt = self.world.settings.time_step;
        let check_every = (SETTLE_CHECK_S / dt).max(1.0) as u64;
        let window = ((fill.settle_window_s / (check_every as Real * dt)).round() as usize).max(1);
        let min_time = fill.min_settle_time_s.min(fill.max_settle_time_s);
        // The drag −γ m v integrated exactly over a step: v ← v e^(−γ Δt), after the step.
        let damping = (-fill.settle_damping_per_s * dt).exp();
        let started = self.world.time;
        // What the bin walls saw before settling is not part of the first window.
        self.take_bin_wall_force();
        let (mut heights, mut forces) = (Vec::new(), Vec::new());
        let mut record = FillSettling {
            criterion: if fill.max_settle_time_s < 2.0 * fill.settle_window_s {
                format!(
                    "a fixed {} s (shorter than two windows)",
                    fill.max_settle_time_s
                )
            } else {
                settle_criterion(&fill)
            },
            damping_per_s: fill.settle_damping_per_s,
            ..FillSettling::default()
        };
        loop {
            self.world.in_pool(|world| {
                (0..check_every)
                    .take_while(|_| !crate::interrupt::requested())
                    .try_for_each(|_| {
                        world.step()?;
                        if damping < 1.0 {
                            world
                                .particles
                                .velocity
                                .iter_mut()
                                .for_each(|v| *v *= damping);
                        }
                        Ok::<(), StepError>(())
                    })
            })?;
            let n = self.world.particles.active_count().max(1) as Real;
            let mean = self.world.particles.kinetic_energy() / n;
            let elapsed = self.world.time - started;
            heights.push(self.surface_height());
            forces.push(self.take_bin_wall_force());
            record.settle_time_s = elapsed;
            record.mean_kinetic_energy_j = mean;
            record.fill_height_m = window_mean(&heights, window);
            record.bin_wall_force_n = window_mean(&forces, window);
            let changes = relative_change(&heights, window).zip(relative_change(&forces, window));
            if let Some((dh, df)) = changes {
                record.windows_compared = true;
                record.fill_height_change = dh;
                record.bin_wall_force_change = df;
            }
            log::debug!(
                "settling {elapsed:.3} s: fill height {:.5} m, bin-wall force {:.4} N, window changes {:.2e} and {:.2e}, mean kinetic energy {mean:.3e} J",
                heights.last().copied().unwrap_or(0.0),
                forces.last().copied().unwrap_or(0.0),
                record.fill_height_change,
                record.bin_wall_force_change
            );
            if crate::interrupt::requested() {
                log::warn!("fill interrupted after {elapsed:.3} s of settling (mean kinetic energy {mean:.3e} J)");
                break;
            }
            progress(elapsed, &record);
            record.settled = elapsed >= min_time
                && mean < fill.settle_kinetic_energy_j
                && changes.is_some_and(|(dh, df)| {
                    dh <= fill.settle_height_tolerance && df <= fill.settle_wall_force_tolerance
                });
            if record.settled || elapsed >= fill.max_settle_time_s {
                // Shorter than two windows (the study's brief settle after an insert is put
                // in) is a fixed time: there was no rule to meet.
                if !record.settled && fill.max_settle_time_s >= 2.0 * fill.settle_window_s {
                    log::warn!(
                        "fill not settled after {elapsed:.2} s (fill height change {:.1e}, bin-wall force change {:.1e}, mean kinetic energy {mean:.3e} J; {}); going on",
                        record.fill_height_change, record.bin_wall_force_change, record.criterion
                    );
                }
                break;
            }
        }
        self.settling = record;
        self.tag_layers();
        self.world.time = 0.0;
        self.world.step_count = 0;
        Ok(())
    }

    /// Which spheres touch another one (a sphere in flight does not).
    fn resting(&self) -> Vec<bool> {
        let mut resting = vec![false; self.world.particles.len()];
        let contacts = &self.world.contacts;
        let p = &self.world.particles;
        for k in 0..contacts.pair_count() {
            let (i, j) = (contacts.first[k] as usize, contacts.second[k] as usize);
            let reach = p.radius[i] + p.radius[j];
            if (p.position[i] - p.position[j]).norm_squared() < reach * reach {
                resting[i] = true;
                resting[j] = true;
            }
        }
        resting
    }

    /// Mean height of the free surface: the top of the highest resting sphere in each column
    /// two largest diameters wide (across x), averaged over the columns that hold one. A
    /// bouncing sphere lifts one column at most, and only while it touches another.
    fn surface_height(&self) -> Real {
        let resting = self.resting();
        let p = &self.world.particles;
        let column = 2.0 * self.config.max_diameter_m();
        let half = 0.5 * self.layout.width;
        let columns = ((self.layout.width / column).ceil() as usize).max(1);
        let mut top = vec![0.0 as Real; columns];
        for i in (0..p.len()).filter(|&i| p.is_active(i) && resting[i]) {
            let k = ((p.position[i].x + half) / column).floor().max(0.0) as usize;
            let k = k.min(columns - 1);
            top[k] = top[k].max(p.position[i].z + p.radius[i]);
        }
        let filled: Vec<Real> = top.into_iter().filter(|&t| t > 0.0).collect();
        filled.iter().sum::<Real>() / filled.len().max(1) as Real
    }

    /// Total normal force on the bin walls (N), averaged since the last call.
    fn take_bin_wall_force(&mut self) -> Real {
        let mut take =
            |w: u16| -> Real { self.world.walls.get_mut(w).take_average().0.iter().sum() };
        let left = take(self.left_bin);
        // The cylinder's one bin wall is both sides.
        if self.right_bin == self.left_bin {
            left
        } else {
            left + take(self.right_bin)
        }
    }

    /// Alternating colour layers by height (paper Fig. 2a).
    fn tag_layers(&mut self) {
        // The surface is the top of the highest sphere that rests on another one: with the
        // paper's nearly elastic contacts (e ≈ 0.99) a few surface spheres may still bounce,
        // and one in flight must not lift the fill top.
        let resting = self.resting();
        let p = &self.world.particles;
        let top_of = |only_resting: bool| {
            (0..p.len())
                .filter(|&i| p.is_active(i) && (resting[i] || !only_resting))
                .map(|i| p.position[i].z + p.radius[i])
                .fold(0.0, Real::max)
        };
        let top = match top_of(true) {
            t if t > 0.0 => t,
            _ => top_of(false),
        };
        let p = &mut self.world.particles;
        self.fill_top = top;
        let layers = self.config.fill.colour_layers.max(1) as Real;
        for i in 0..p.len() {
            let fraction = (p.position[i].z / top).clamp(0.0, 0.999_999);
            p.layer[i] = (fraction * layers) as u8;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::relative_change;

    #[test]
    fn relative_change_compares_the_last_two_windows() {
        assert_eq!(relative_change(&[1.0, 1.0, 1.0], 2), None);
        // Windows [2, 2] and [1, 1, ...]: means 1 → 2, change 1/2.
        assert_eq!(relative_change(&[5.0, 1.0, 1.0, 2.0, 2.0], 2), Some(0.5));
        assert_eq!(relative_change(&[0.0, 0.0], 1), Some(0.0));
        let settled = [0.40, 0.41, 0.405, 0.4051, 0.4049, 0.4050];
        let change = relative_change(&settled, 2).unwrap();
        assert!((change - 0.0001 / 0.40505).abs() < 1e-12, "{change}");
    }
}
