//! One EKF over the whole body: the five other nodes' positions relative to the pelvis
//! node and their rates, updated by all 15 ranges. An alternative to the 15 pair
//! filters of [`crate::pair_ekf`]; the pipeline runs it with
//! [`crate::pipeline::PipelineConfig::body_filter`].
//!
//! # Why
//! A pair filter observes only the length of its own vector; the vector's direction
//! comes from double-integrated accelerations, and those carry the nodes' heading errors:
//! a six-axis node cannot observe heading, and the T-pose leaves a strap's rotation on
//! its segment in the node's heading, 5–6° on a wrist, which turns its world
//! acceleration. The 15 distances between six points fix their shape up to a rotation:
//! 12 of the state's 15 position degrees of freedom are observed at every ranging round,
//! so acceleration errors no longer pile up in the directions the ranges cannot see.
//! In the realistic simulation, through the pipeline over the test split, this filter's
//! distances are 3.87 cm RMSE off against the pair filters' 4.81 cm (raw ranges about
//! 8 cm; `docs/results/pose.md`; per clip and seed: `tests/realistic.rs`, `body_vs_pair`).
//!
//! # Model
//! State `[p_0 … p_4, v_0 … v_4]` (30, world frame, m and m/s): node k's mount relative
//! to the pelvis node's, for the sensor order of [`SensorId`] less the pelvis. Predict
//! with the gravity-free world accelerations, `a_k − a_pelvis`: `p += dt·v + dt²/2·a`,
//! `v += dt·a`. Each node's acceleration error is white, `σ_a` per axis; the pelvis's
//! enters every relative acceleration, so `Q` couples all five nodes. A range of pair
//! (i, j) is `‖p_j − p_i‖` (the pelvis at the origin), a scalar update behind a
//! Mahalanobis gate. The whole configuration's rotation about the pelvis leaves every
//! range unchanged and is held only by the accelerations; a zero-mean prior on each
//! node's relative velocity, once per ranging round, keeps it from drifting (body parts
//! move back and forth around each other).
//!
//! A gate alone can lock a filter out: once a node's estimate is off by more than the
//! gate's reach while its covariance still claims confidence, every one of its ranges is
//! refused and it is dead-reckoned away for good (a CMU playground clip walked a wrist 8 m
//! off in 4 s). So, as the pair filters do, a node whose ranges have been refused
//! more often than fused ([`BodyEkfConfig::max_net_rejections`]) counts as lost: its
//! position uncertainty is widened to cover the innovation and the range is fused, and the
//! next round's other ranges pin it down again (the pelvis lost: the others' common
//! offset widened).

use glam::DVec3;
use uip_proto::{Pair, SensorId, SENSOR_COUNT};

use crate::matrix::{Mat, Vector};
use crate::pair_ekf::{EkfError, UpdateOutcome, MAX_PREDICT_DT_S};
use crate::replay::{Replayable, Replayed};

/// Nodes with a position in the state: all but the pelvis, whose mount is the origin.
pub const TRACKED: usize = SENSOR_COUNT - 1;
/// Size of the state `[p_0 … p_4, v_0 … v_4]`.
pub const STATE_DIM: usize = 6 * TRACKED;
const VEL: usize = 3 * TRACKED;

type StateVec = Vector<STATE_DIM>;

/// A measurement row `h` with at most six non-zero entries (a range touches two nodes'
/// positions, a velocity prior one entry). `P h` and `hᵀ P h` then cost 30 × 6 products
/// instead of 30 × 30: per frame the filter reads 15 distance variances and fuses about
/// six ranges, and the dense products were most of its time.
#[derive(Debug, Clone, Copy)]
struct SparseRow {
    entries: [(usize, f64); 6],
    len: usize,
}

impl SparseRow {
    const EMPTY: SparseRow = SparseRow { entries: [(0, 0.0); 6], len: 0 };

    fn unit(i: usize) -> Self {
        let mut row = Self::EMPTY;
        row.push_entry(i, 1.0);
        row
    }

    fn push_entry(&mut self, i: usize, v: f64) {
        self.entries[self.len] = (i, v);
        self.len += 1;
    }

    /// `(index, value)` in the order they were pushed.
    fn entries(&self) -> &[(usize, f64)] {
        &self.entries[..self.len]
    }

    /// The entries in increasing index order, as [`Mat::joseph_update`] takes them.
    fn by_index(&self) -> Self {
        let mut sorted = *self;
        sorted.entries[..self.len].sort_unstable_by_key(|&(i, _)| i);
        sorted
    }

    /// `P h`.
    fn times(&self, p: &Mat<STATE_DIM>) -> StateVec {
        core::array::from_fn(|i| self.entries().iter().map(|&(j, v)| p.0[i][j] * v).sum())
    }

    /// `hᵀ v`.
    fn dot(&self, v: &StateVec) -> f64 {
        self.entries().iter().map(|&(j, h)| h * v[j]).sum()
    }

    /// `hᵀ P h`, from the entries of `P h` that `h` reads: the same sums as
    /// `self.dot(&self.times(p))`, in the same order, without the other 24 rows (the
    /// filter reads 15 distance variances a frame).
    fn quadratic_form(&self, p: &Mat<STATE_DIM>) -> f64 {
        let row = |i: usize| -> f64 { self.entries().iter().map(|&(j, v)| p.0[i][j] * v).sum() };
        self.entries().iter().map(|&(i, h)| h * row(i)).sum()
    }
}

/// Position uncertainty a lost node is given on top of the innovation, m: about the reach
/// of a limb, so the next ranges can place it anywhere on the body.
const LOST_POSITION_STD_M: f64 = 0.5;

/// Settings of a [`BodyEkf`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyEkfConfig {
    /// Per-axis standard deviation of each node's world acceleration error, per step,
    /// m/s², modelled as white. Default 1.0: mostly the nodes' orientation errors turning
    /// their accelerations (in the realistic simulation 0.65–1.0 did best, 0.4 and 1.5
    /// 0.2–0.7 cm worse).
    pub acc_std_mps2: f64,
    /// Standard deviation of the zero-mean prior on each axis of each node's relative
    /// velocity, m/s, applied by [`BodyEkf::apply_velocity_prior`]; `None` for none.
    /// Default 1.0 (2.0 did as well, none 0.1–0.2 cm worse).
    pub velocity_prior_std_mps: Option<f64>,
    /// Mahalanobis gate on a range's normalised innovation squared (1 dof). Default 200
    /// (14σ): gross outliers only. In fast motion the filter's covariance understates
    /// its error (the accelerations' orientation errors grow with the motion), and a
    /// tighter gate refused good ranges there: at 50 a playground clip (CMU 01_12)
    /// reacquired a wrist again and again, 12.5 cm RMSE against 6.0 cm at 200; on 300
    /// train clips 50 and 200 give the same 3.58 cm.
    pub gate_nis: f64,
    /// When a node's refused ranges outnumber its fused ones by more than this (each of
    /// its five pairs counts; a fused range takes one off, never below zero) the node is
    /// taken as lost and reacquired (module docs). A count, not a run: a lost node can
    /// have a pair whose length its wrong place happens to keep. Default 6; a tracked
    /// node has most of its ranges fused, so the count only grows when it is lost.
    pub max_net_rejections: u32,
    /// Initial per-axis position uncertainty, m (the wearer's T-pose against the body
    /// model's).
    pub initial_position_std_m: f64,
    /// Initial per-axis velocity uncertainty, m/s (standing still).
    pub initial_velocity_std_mps: f64,
}

impl Default for BodyEkfConfig {
    fn default() -> Self {
        BodyEkfConfig {
            acc_std_mps2: 1.0,
            velocity_prior_std_mps: Some(1.0),
            gate_nis: 200.0,
            max_net_rejections: 6,
            initial_position_std_m: 0.1,
            initial_velocity_std_mps: 0.1,
        }
    }
}

/// The EKF of the whole body's node geometry (module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct BodyEkf {
    config: BodyEkfConfig,
    x: StateVec,
    p: Mat<STATE_DIM>,
    /// Each node's refused ranges less its fused ones, never below zero, by
    /// [`SensorId::index`] (a lost node can still have a pair or two pass the gate).
    rejections: [u32; SENSOR_COUNT],
}

/// Index of `id`'s position in the state, or `None` for the pelvis (the origin).
fn slot(id: SensorId) -> Option<usize> {
    (id != SensorId::Pelvis).then(|| 3 * id.index())
}

impl BodyEkf {
    /// A filter at the given mount positions relative to the pelvis node's (world frame,
    /// m; indexed by [`SensorId::index`], the pelvis's entry ignored), at rest.
    ///
    /// # Errors
    /// [`EkfError::BadConfig`] for a negative or non-finite setting,
    /// [`EkfError::NonFiniteInput`] for a non-finite position.
    pub fn new(mounts_rel_pelvis_m: &[DVec3; SENSOR_COUNT], config: BodyEkfConfig) -> Result<Self, EkfError> {
        let positive = |v: f64| v.is_finite() && v > 0.0;
        if !(positive(config.acc_std_mps2)
            && positive(config.gate_nis)
            && positive(config.initial_position_std_m)
            && positive(config.initial_velocity_std_mps)
            && config.velocity_prior_std_mps.is_none_or(positive))
        {
            return Err(EkfError::BadConfig);
        }
        let mut x = [0.0; STATE_DIM];
        for id in SensorId::ALL {
            let Some(s) = slot(id) else { continue };
            let m = mounts_rel_pelvis_m[id.index()];
            if !m.is_finite() {
                return Err(EkfError::NonFiniteInput);
            }
            x[s..s + 3].copy_from_slice(&m.to_array());
        }
        let (sp, sv) = (config.initial_position_std_m.powi(2), config.initial_velocity_std_mps.powi(2));
        let p = Mat::from_diagonal(core::array::from_fn(|i| if i < VEL { sp } else { sv }));
        Ok(BodyEkf { config, x, p, rejections: [0; SENSOR_COUNT] })
    }

    /// Node `id`'s mount relative to the pelvis node's, world frame, m.
    #[must_use]
    pub fn position_m(&self, id: SensorId) -> DVec3 {
        slot(id).map_or(DVec3::ZERO, |s| DVec3::from_slice(&self.x[s..s + 3]))
    }

    /// The filtered distance of `pair`, m.
    #[must_use]
    pub fn distance_m(&self, pair: Pair) -> f64 {
        (self.position_m(pair.b()) - self.position_m(pair.a())).length()
    }

    /// Variance of [`BodyEkf::distance_m`], m² (first order).
    #[must_use]
    pub fn distance_variance_m2(&self, pair: Pair) -> f64 {
        self.range_jacobian(pair).map_or(f64::INFINITY, |(h, _)| h.quadratic_form(&self.p))
    }

    /// Dead-reckons `dt_s` ahead with every node's gravity-free world acceleration, m/s²
    /// (indexed by [`SensorId::index`]).
    ///
    /// # Errors
    /// [`EkfError::BadTimeStep`] outside `(0, MAX_PREDICT_DT_S]`,
    /// [`EkfError::NonFiniteInput`] for a non-finite acceleration; the state is unchanged.
    pub fn predict(&mut self, dt_s: f64, acc_world_mps2: &[DVec3; SENSOR_COUNT]) -> Result<(), EkfError> {
        if !dt_s.is_finite() || dt_s <= 0.0 || dt_s > MAX_PREDICT_DT_S {
            return Err(EkfError::BadTimeStep { dt_s });
        }
        if acc_world_mps2.iter().any(|a| !a.is_finite()) {
            return Err(EkfError::NonFiniteInput);
        }
        let pelvis = acc_world_mps2[SensorId::Pelvis.index()];
        let mut x = self.x;
        for id in SensorId::ALL {
            let Some(s) = slot(id) else { continue };
            let a = acc_world_mps2[id.index()] - pelvis;
            for axis in 0..3 {
                x[s + axis] += dt_s * x[VEL + s + axis] + 0.5 * dt_s * dt_s * a[axis];
                x[VEL + s + axis] += dt_s * a[axis];
            }
        }
        // F P Fᵀ with F = [[I, dt I], [0, I]], by blocks (O(N²)), in place: each new
        // (i, j), (i, V+j), (V+i, j) entry reads only the old values of these three and
        // (V+i, V+j), which keeps its value. The old P is kept to be restored on failure.
        let before = self.p;
        let p = &mut self.p.0;
        for i in 0..VEL {
            for j in 0..VEL {
                let (pp, pv, vp, vv) = (p[i][j], p[i][VEL + j], p[VEL + i][j], p[VEL + i][VEL + j]);
                p[i][j] = pp + dt_s * (pv + vp) + dt_s * dt_s * vv;
                p[i][VEL + j] = pv + dt_s * vv;
                p[VEL + i][j] = vp + dt_s * vv;
            }
        }
        // Q: node k's relative acceleration error is e_k − e_pelvis, so
        // cov(k, l) = (δ_kl + 1) σ_a² per axis, mapped through [dt²/2; dt].
        let var = self.config.acc_std_mps2.powi(2);
        let (wx, wv) = (0.5 * dt_s * dt_s, dt_s);
        for k in 0..TRACKED {
            for l in 0..TRACKED {
                let c = if k == l { 2.0 * var } else { var };
                for axis in 0..3 {
                    let (pk, pl) = (3 * k + axis, 3 * l + axis);
                    p[pk][pl] += wx * wx * c;
                    p[pk][VEL + pl] += wx * wv * c;
                    p[VEL + pk][pl] += wv * wx * c;
                    p[VEL + pk][VEL + pl] += wv * wv * c;
                }
            }
        }
        if !self.p.symmetrize_covariance() || x.iter().any(|v| !v.is_finite()) {
            self.p = before;
            return Err(EkfError::Diverged);
        }
        self.x = x;
        Ok(())
    }

    /// `(H, predicted range)` of `pair`'s range, or `None` when its two nodes sit on top of
    /// each other (no direction to linearise about).
    fn range_jacobian(&self, pair: Pair) -> Option<(SparseRow, f64)> {
        let d = self.position_m(pair.b()) - self.position_m(pair.a());
        let length = d.length();
        if !(length > 1e-3) {
            return None;
        }
        let u = d / length;
        let mut h = SparseRow::EMPTY;
        for (id, sign) in [(pair.b(), 1.0), (pair.a(), -1.0)] {
            if let Some(s) = slot(id) {
                for axis in 0..3 {
                    h.push_entry(s + axis, sign * u[axis]);
                }
            }
        }
        Some((h, length))
    }

    /// Fuses a range of `pair`, m, with its variance, m².
    ///
    /// # Errors
    /// [`EkfError::NonFiniteInput`] / [`EkfError::BadVariance`] for bad inputs,
    /// [`EkfError::Diverged`] when the update would break the state; unchanged then.
    pub fn update_range(&mut self, pair: Pair, distance_m: f64, variance_m2: f64) -> Result<UpdateOutcome, EkfError> {
        if !distance_m.is_finite() {
            return Err(EkfError::NonFiniteInput);
        }
        if !(variance_m2.is_finite() && variance_m2 > 0.0) {
            return Err(EkfError::BadVariance);
        }
        let Some((h, length)) = self.range_jacobian(pair) else { return Ok(UpdateOutcome::Skipped) };
        let innovation = distance_m - length;
        let s = h.quadratic_form(&self.p) + variance_m2;
        let nis = innovation * innovation / s;
        if !nis.is_finite() {
            return Err(EkfError::Diverged);
        }
        let (a, b) = (pair.a().index(), pair.b().index());
        if nis <= self.config.gate_nis {
            self.apply(&h, innovation, variance_m2)?;
            self.rejections[a] = self.rejections[a].saturating_sub(1);
            self.rejections[b] = self.rejections[b].saturating_sub(1);
            return Ok(UpdateOutcome::Accepted { innovation, nis });
        }
        self.rejections[a] += 1;
        self.rejections[b] += 1;
        let lost = [pair.a(), pair.b()].map(|id| self.rejections[id.index()] > self.config.max_net_rejections);
        if !lost.contains(&true) {
            return Ok(UpdateOutcome::Rejected { innovation, nis });
        }
        // Lost: what the filter believed about the node is forgotten. Its position
        // (the pelvis's: everyone's common offset) gets an uncertainty that covers the
        // innovation and the body's size, its velocity zero with the prior's uncertainty,
        // its correlations with the rest none; then the range is fused, and the next
        // ranges relocate it.
        let backup = self.clone();
        let grow = innovation * innovation + LOST_POSITION_STD_M * LOST_POSITION_STD_M;
        let grow_v = self.config.velocity_prior_std_mps.unwrap_or(1.0).powi(2);
        for (id, _) in [pair.a(), pair.b()].into_iter().zip(lost).filter(|&(_, l)| l) {
            match slot(id) {
                Some(s) => {
                    for block in [s, VEL + s] {
                        for i in block..block + 3 {
                            for j in 0..STATE_DIM {
                                self.p.0[i][j] = 0.0;
                                self.p.0[j][i] = 0.0;
                            }
                        }
                    }
                    for axis in 0..3 {
                        self.p.0[s + axis][s + axis] = grow;
                        self.p.0[VEL + s + axis][VEL + s + axis] = grow_v;
                        self.x[VEL + s + axis] = 0.0; // the velocity that carried it away
                    }
                }
                None => {
                    for k in 0..TRACKED {
                        for l in 0..TRACKED {
                            for axis in 0..3 {
                                self.p.0[3 * k + axis][3 * l + axis] += grow;
                            }
                        }
                    }
                }
            }
        }
        if let Err(e) = self.apply(&h, innovation, variance_m2) {
            *self = backup;
            return Err(e);
        }
        for (id, l) in [pair.a(), pair.b()].into_iter().zip(lost) {
            if l {
                self.rejections[id.index()] = 0;
            }
        }
        Ok(UpdateOutcome::Reacquired { innovation })
    }

    /// The zero-mean prior on every node's relative velocity
    /// ([`BodyEkfConfig::velocity_prior_std_mps`]); call once per ranging round.
    ///
    /// # Errors
    /// [`EkfError::Diverged`] when an update would break the state (the ones before it
    /// stay applied).
    pub fn apply_velocity_prior(&mut self) -> Result<(), EkfError> {
        let Some(std) = self.config.velocity_prior_std_mps else { return Ok(()) };
        for i in VEL..STATE_DIM {
            self.apply(&SparseRow::unit(i), -self.x[i], std * std)?;
        }
        Ok(())
    }

    /// Kalman step in Joseph form; commits only a finite result.
    fn apply(&mut self, h: &SparseRow, innovation: f64, variance: f64) -> Result<(), EkfError> {
        let ph = h.times(&self.p);
        let s = h.dot(&ph) + variance;
        if s.is_nan() || s <= 0.0 {
            return Err(EkfError::Diverged);
        }
        let k = ph.map(|v| v / s);
        let x: StateVec = core::array::from_fn(|i| self.x[i] + innovation * k[i]);
        if x.iter().any(|v| !v.is_finite()) {
            return Err(EkfError::Diverged);
        }
        let before = self.p;
        self.p.joseph_update(&k, h.by_index().entries(), variance);
        if !self.p.symmetrize_covariance() {
            self.p = before;
            return Err(EkfError::Diverged);
        }
        self.x = x;
        Ok(())
    }
}

/// What a [`BodyEkf`] on a time line is given besides predictions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum BodyMeasurement {
    /// A range of a pair, m, with its variance, m².
    Range { pair: Pair, distance_m: f64, variance_m2: f64 },
    /// [`BodyEkf::apply_velocity_prior`], once per ranging round.
    VelocityPrior,
}

impl Replayable for BodyEkf {
    type Input = [DVec3; SENSOR_COUNT];
    type Measurement = BodyMeasurement;

    fn predict(&mut self, dt_s: f64, acc: &[DVec3; SENSOR_COUNT]) -> Result<(), EkfError> {
        BodyEkf::predict(self, dt_s, acc)
    }

    fn measure(&mut self, m: &BodyMeasurement) -> Result<UpdateOutcome, EkfError> {
        match *m {
            BodyMeasurement::Range { pair, distance_m, variance_m2 } => self.update_range(pair, distance_m, variance_m2),
            BodyMeasurement::VelocityPrior => self.apply_velocity_prior().map(|()| UpdateOutcome::Accepted { innovation: 0.0, nis: 0.0 }),
        }
    }
}

/// The body EKF on a time line: ranges fused at their own time ([`crate::replay`]).
pub type ReplayBodyEkf = Replayed<BodyEkf>;

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    /// A T-pose-like layout, m, relative to the pelvis node.
    fn layout() -> [DVec3; SENSOR_COUNT] {
        [
            DVec3::new(0.8, 0.35, 0.0),
            DVec3::new(-0.8, 0.35, 0.0),
            DVec3::new(0.1, -0.45, 0.05),
            DVec3::new(-0.1, -0.45, 0.05),
            DVec3::new(0.0, 0.6, 0.05),
            DVec3::ZERO,
        ]
    }

    fn distance(pos: &[DVec3; SENSOR_COUNT], pair: Pair) -> f64 {
        (pos[pair.b().index()] - pos[pair.a().index()]).length()
    }

    #[test]
    fn a_moving_body_with_exact_inputs_is_followed_exactly() {
        // Every node on its own circle about the pelvis, which itself accelerates: the
        // relative accelerations alone carry the motion, the ranges confirm it.
        let rest = layout();
        let at = |t: f64| -> [DVec3; SENSOR_COUNT] {
            core::array::from_fn(|n| {
                let w = 2.0 + n as f64;
                let pelvis = DVec3::new(0.3 * t * t, 0.0, 0.0);
                if n == SensorId::Pelvis.index() { pelvis } else { pelvis + rest[n] + 0.1 * DVec3::new((w * t).sin(), (w * t).cos() - 1.0, 0.0) }
            })
        };
        let acc = |t: f64| -> [DVec3; SENSOR_COUNT] {
            core::array::from_fn(|n| {
                let w = 2.0 + n as f64;
                let pelvis = DVec3::new(0.6, 0.0, 0.0);
                if n == SensorId::Pelvis.index() { pelvis } else { pelvis - 0.1 * w * w * DVec3::new((w * t).sin(), (w * t).cos(), 0.0) }
            })
        };
        let rel = |pos: [DVec3; SENSOR_COUNT]| pos.map(|p| p - pos[SensorId::Pelvis.index()]);
        let mut f = BodyEkf::new(&rel(at(0.0)), BodyEkfConfig { velocity_prior_std_mps: None, ..Default::default() }).unwrap();
        // The filter starts at rest while the nodes already move (up to 0.7 m/s): the
        // ranges have to teach it their velocities within the first second.
        let dt = 0.001;
        let mut worst: f64 = 0.0;
        for step in 1..=3000 {
            let t = step as f64 * dt;
            f.predict(dt, &acc(t - 0.5 * dt)).unwrap();
            if step % 40 == 0 {
                let pos = at(t);
                for pair in Pair::all() {
                    f.update_range(pair, distance(&pos, pair), 0.001f64.powi(2)).unwrap();
                }
                if t > 1.0 {
                    for pair in Pair::all() {
                        worst = worst.max((f.distance_m(pair) - distance(&pos, pair)).abs());
                    }
                }
            }
        }
        assert!(worst < 0.005, "worst distance error {worst} m");
    }

    #[test]
    fn noisy_ranges_of_a_still_body_are_averaged() {
        let pos = layout();
        let mut rng = rand::rngs::StdRng::seed_from_u64(3);
        let noise = rand_distr::Normal::new(0.0, 0.083).unwrap();
        let mut f = BodyEkf::new(&pos, BodyEkfConfig::default()).unwrap();
        let (mut raw, mut filtered) = (Vec::new(), Vec::new());
        for round in 0..250 {
            for _ in 0..4 {
                f.predict(0.01, &[DVec3::ZERO; SENSOR_COUNT]).unwrap();
            }
            for pair in Pair::all() {
                let d = distance(&pos, pair) + rng.sample(noise);
                f.update_range(pair, d, 0.083f64.powi(2)).unwrap();
                if round > 50 {
                    raw.push(d - distance(&pos, pair));
                }
            }
            f.apply_velocity_prior().unwrap();
            if round > 50 {
                filtered.extend(Pair::all().map(|pair| f.distance_m(pair) - distance(&pos, pair)));
            }
        }
        let rms = |v: &[f64]| (v.iter().map(|e| e * e).sum::<f64>() / v.len() as f64).sqrt();
        assert!(rms(&filtered) < 0.3 * rms(&raw), "filtered {} raw {}", rms(&filtered), rms(&raw));
        let pair = Pair::all().next().unwrap();
        assert!(f.distance_variance_m2(pair) < 0.083f64.powi(2) / 4.0);
        // The short form of a range's hᵀ P h is the long one to the bit, on a P with
        // every node correlated with every other.
        for pair in Pair::all() {
            let (h, _) = f.range_jacobian(pair).unwrap();
            assert_eq!(h.quadratic_form(&f.p).to_bits(), h.dot(&h.times(&f.p)).to_bits(), "{pair:?}");
        }
    }

    #[test]
    fn a_lost_node_is_found_again() {
        // The filter is sure of a left wrist 3 m from where it is: most of its ranges
        // lie far outside the gate (two pass: the wrong place keeps their lengths).
        // Without reacquisition it would stay there.
        // A body that is not flat (knees forward, head back), so that the other nodes
        // tell a wrist in front of them from its mirror image behind.
        let mut truth = layout();
        truth[SensorId::LeftKnee.index()].z = 0.3;
        truth[SensorId::RightKnee.index()].z = 0.25;
        truth[SensorId::Head.index()].z = -0.2;
        let mut start = truth;
        start[SensorId::LeftWrist.index()] += DVec3::new(0.0, -2.4, 1.8);
        let config = BodyEkfConfig { initial_position_std_m: 0.01, ..Default::default() };
        let mut f = BodyEkf::new(&start, config).unwrap();
        let mut outcomes = Vec::new();
        for _round in 0..25 {
            for _ in 0..4 {
                f.predict(0.01, &[DVec3::ZERO; SENSOR_COUNT]).unwrap();
            }
            for pair in Pair::all() {
                outcomes.push(f.update_range(pair, distance(&truth, pair), 0.051f64.powi(2)).unwrap());
            }
            f.apply_velocity_prior().unwrap();
        }
        assert!(outcomes.iter().any(|o| matches!(o, UpdateOutcome::Reacquired { .. })));
        // The ranges fix the shape, not its rotation about the pelvis: the distances are
        // what must come back (locked out, the wrist's stay 2.5 m off), within what the
        // relinearisation from 3 m away leaves in a second.
        for pair in Pair::all() {
            assert!((f.distance_m(pair) - distance(&truth, pair)).abs() < 0.15, "{pair:?}");
        }
    }

    #[test]
    fn bad_inputs_are_refused_and_leave_the_state_alone() {
        let mut f = BodyEkf::new(&layout(), BodyEkfConfig::default()).unwrap();
        let before = f.clone();
        let pair = Pair::all().next().unwrap();
        assert_eq!(f.update_range(pair, f64::NAN, 0.01), Err(EkfError::NonFiniteInput));
        assert_eq!(f.update_range(pair, 1.0, 0.0), Err(EkfError::BadVariance));
        let mut acc = [DVec3::ZERO; SENSOR_COUNT];
        acc[2] = DVec3::new(f64::NAN, 0.0, 0.0);
        assert_eq!(f.predict(0.01, &acc), Err(EkfError::NonFiniteInput));
        assert!(matches!(f.predict(0.0, &[DVec3::ZERO; SENSOR_COUNT]), Err(EkfError::BadTimeStep { .. })));
        assert_eq!(f, before);
        // A wild range is gated out, not fused.
        let mut gated = f.clone();
        assert!(matches!(gated.update_range(pair, 25.0, 0.051f64.powi(2)), Ok(UpdateOutcome::Rejected { .. })));
        assert_eq!((gated.x, gated.p), (before.x, before.p));
        let mut bad = BodyEkfConfig::default();
        bad.acc_std_mps2 = -1.0;
        assert_eq!(BodyEkf::new(&layout(), bad), Err(EkfError::BadConfig));
    }
}
