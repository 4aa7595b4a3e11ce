//! The frame clock: when a model-rate frame is due, and what it holds (every node
//! interpolated to the frame time, the pair filters advanced to it).

use glam::{DQuat, DVec3};
use uip_proto::{SensorId, PAIR_COUNT, SENSOR_COUNT};

use super::heading::reference_of;
use super::Pipeline;
use crate::features::{self, MODEL_INPUT_LEN};

/// One output frame at the model rate.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// Host time of the frame, s.
    pub time_s: f64,
    /// Segment orientation per sensor, model world (y up).
    pub ori_world: [DQuat; SENSOR_COUNT],
    /// Free acceleration per sensor, model world, m/s^2.
    pub acc_world: [DVec3; SENSOR_COUNT],
    /// Filtered distance per pair, m (NaN until the pair's filter has started).
    pub distance_m: [f64; PAIR_COUNT],
    /// Variance of the filtered distance, m^2.
    pub distance_var_m2: [f64; PAIR_COUNT],
    /// Time since the pair's last accepted range, s (infinite if none yet).
    pub distance_age_s: [f64; PAIR_COUNT],
    /// Latest calibrated raw range per pair, m (NaN if none).
    pub raw_distance_m: [f64; PAIR_COUNT],
    /// Node had no fresh data for this frame (held at its last state, or absent).
    pub node_stale: [bool; SENSOR_COUNT],
    /// Node's heading is off by an unknown angle since a gap or reboot
    /// ([`super::Heading::Lost`]): its orientation about the vertical is not to be trusted.
    pub heading_lost: [bool; SENSOR_COUNT],
}

impl Frame {
    /// The model's input for this frame (see [`crate::features`]).
    #[must_use]
    pub fn model_input(&self, normaliser_m: f64) -> [f32; MODEL_INPUT_LEN] {
        let ori = self.ori_world.map(glam::DMat3::from_quat);
        let dist = core::array::from_fn(|k| {
            let d = self.distance_m[k];
            if d.is_finite() { d } else { self.raw_distance_m[k] }
        });
        features::model_input(&ori, &self.acc_world, &dist, normaliser_m)
    }
}

/// How far (s) beyond `max_wait_s` the frame clock may lag the host clock and still
/// emit every frame in between: a caller polling late catches up within this, a jump
/// further ahead is skipped (counted in `PipelineStats::frames_skipped`).
pub const MAX_CATCH_UP_S: f64 = 1.0;

impl Pipeline {
    /// Nodes that currently hold frames back: heard within the timeout.
    fn active(&self, now_s: f64) -> [bool; SENSOR_COUNT] {
        core::array::from_fn(|i| {
            self.nodes[i].last_heard_host_s.is_some_and(|t| now_s - t <= self.config.node_timeout_s)
                && !self.nodes[i].history.is_empty()
        })
    }

    /// Emits every frame due by host time `now_s`; returns how many are ready.
    pub fn poll(&mut self, now_s: f64) -> usize {
        if !now_s.is_finite() {
            return self.ready.len();
        }
        let now_s = now_s.max(self.latest_host_s);
        let dt = 1.0 / self.config.model_rate_hz;
        if self.next_frame_s.is_none() {
            // Start the frame clock at the first moment every node seen so far has data.
            let starts: Vec<f64> = self.nodes.iter().filter_map(|n| n.first_sample_host_s).collect();
            if let Some(start) = starts.iter().cloned().reduce(f64::max) {
                self.next_frame_s = Some(start);
            } else {
                return self.ready.len();
            }
        }
        if let Some(t) = self.next_frame_s {
            // The host clock jumped ahead (a laptop waking from sleep, a replay seeking):
            // skip to the present instead of emitting every missed frame. Frames are due
            // at most `max_wait_s` behind `now_s`, plus the catch-up a slow caller needs.
            let behind = now_s - self.config.max_wait_s - MAX_CATCH_UP_S - t;
            if behind > 0.0 {
                let skip = (behind / dt).ceil();
                self.next_frame_s = Some(t + skip * dt);
                self.frames_skipped += skip as u64;
            }
        }
        loop {
            let Some(t) = self.next_frame_s else { break };
            let active = self.active(now_s);
            if !self.nodes.iter().any(|n| n.fresh_at(t)) {
                // Every node has a gap at `t` but data after it, and the frame is due:
                // the frames of the gap would be made of nothing. Skip them to where the
                // data resumes.
                if let Some(resume) = self.nodes.iter().filter_map(|n| n.first_sample_after(t)).reduce(f64::min) {
                    if now_s >= t + self.config.max_wait_s && resume > t + dt {
                        let skip = ((resume - t) / dt).floor();
                        self.next_frame_s = Some(t + skip * dt);
                        self.frames_skipped += skip as u64;
                        continue;
                    }
                }
            }
            if !self.nodes.iter().any(|n| n.newest_host_s().is_some_and(|d| d >= t)) {
                // No node has data for this frame: there is nothing to make it of (a late
                // node is held and flagged only while another one is fresh). The clock
                // stops here and, once the nodes have been gone past the timeout,
                // restarts from the data when it flows again.
                if now_s >= t + self.config.node_timeout_s {
                    self.next_frame_s = None;
                    for n in &mut self.nodes {
                        n.first_sample_host_s = None;
                    }
                }
                break;
            }
            let all_fresh = (0..SENSOR_COUNT).all(|i| !active[i] || self.nodes[i].newest_host_s().is_some_and(|n| n >= t));
            let any_data = self.nodes.iter().any(|n| !n.history.is_empty());
            if !any_data || !(all_fresh || now_s >= t + self.config.max_wait_s) || t > now_s + dt {
                break;
            }
            let frame = self.make_frame(t);
            self.ready.push_back(frame);
            self.next_frame_s = Some(t + dt);
        }
        self.ready.len()
    }

    fn make_frame(&mut self, t: f64) -> Frame {
        let mut ori_world = [DQuat::IDENTITY; SENSOR_COUNT];
        let mut acc_world = [DVec3::ZERO; SENSOR_COUNT];
        let mut node_stale = [true; SENSOR_COUNT];
        for (i, n) in self.nodes.iter().enumerate() {
            if let Some((q, a)) = n.at(t) {
                ori_world[i] = q;
                acc_world[i] = a;
                node_stale[i] = !n.fresh_at(t);
            }
        }
        self.track_headings(t, &mut ori_world, &mut acc_world, &node_stale);
        let heading_lost = core::array::from_fn(|i| self.nodes[i].heading.state.is_lost());
        let pairs = self.advance_pairs(t, &ori_world, &acc_world, &node_stale);
        Frame {
            time_s: t,
            ori_world,
            acc_world,
            distance_m: pairs.distance_m,
            distance_var_m2: pairs.distance_var_m2,
            distance_age_s: pairs.distance_age_s,
            raw_distance_m: pairs.raw_distance_m,
            node_stale,
            heading_lost,
        }
    }

    /// Feeds every node's heading tracker with this frame and applies a re-estimated
    /// heading to the node's calibration and to this frame's values.
    fn track_headings(&mut self, t: f64, ori_world: &mut [DQuat; SENSOR_COUNT], acc_world: &mut [DVec3; SENSOR_COUNT], stale: &[bool; SENSOR_COUNT]) {
        let dt = 1.0 / self.config.model_rate_hz;
        for id in SensorId::ALL {
            let reference = reference_of(id);
            let (i, r) = (id.index(), reference.index());
            let lost = self.nodes[i].heading.state.is_lost();
            if stale[i] || self.nodes[i].history.is_empty() || (lost && !self.config.reestimate_heading) {
                continue;
            }
            let reference_usable = !stale[r] && !self.nodes[r].history.is_empty() && !self.nodes[r].heading.state.is_lost();
            let correction = if reference_usable {
                self.nodes[i].heading.observe(ori_world[i], ori_world[r], reference, dt, t)
            } else {
                // Every reference lost too: the pelvis becomes the body's reference.
                if id == SensorId::Pelvis {
                    self.nodes[i].heading.reanchor(t);
                }
                None
            };
            let Some(yaw) = correction else { continue };
            // The same yaw about earth z (E2W maps earth z to world y).
            let cal = &mut self.nodes[i].calibration;
            cal.earth_heading = (DQuat::from_rotation_z(yaw) * cal.earth_heading).normalize();
            let turn = DQuat::from_axis_angle(crate::frames::MODEL_UP, yaw);
            ori_world[i] = (turn * ori_world[i]).normalize();
            acc_world[i] = turn * acc_world[i];
        }
    }
}
