//! The status report of a pipeline as JSON: one shape for the browser (wasm) and
//! Python, so the status panel and analysis scripts read the same keys.

use serde_json::json;

use crate::pipeline::{Heading, HeadingLoss, NodeStats, PipelineStats};

/// A node's heading state (see [`Heading`]).
fn heading_json(n: &NodeStats) -> serde_json::Value {
    let cause = |c: HeadingLoss| match c {
        HeadingLoss::Gap { seconds } => (json!("gap"), finite(seconds)),
        HeadingLoss::Reboot => (json!("reboot"), serde_json::Value::Null),
    };
    let age_ms = n.heading_changed_s_ago.map(|s| finite(s * 1000.0));
    match n.heading {
        Heading::Trusted => json!({"state": "trusted", "cause": null}),
        Heading::Lost { cause: c, .. } => {
            let (cause, gap_s) = cause(c);
            json!({"state": "lost", "cause": cause, "gap_s": gap_s, "age_ms": age_ms})
        }
        Heading::Reestimated { cause: c, correction_rad, against, .. } => {
            let (cause, gap_s) = cause(c);
            json!({
                "state": "reestimated",
                "cause": cause,
                "gap_s": gap_s,
                "age_ms": age_ms,
                "correction_deg": finite(correction_rad.to_degrees()),
                "against": against.map(|a| a.name()),
            })
        }
    }
}

fn finite(v: f64) -> serde_json::Value {
    if v.is_finite() { json!(v) } else { serde_json::Value::Null }
}

/// `{nodes: [{name, packets, lost, duplicates, reordered, uwb_packets, uwb_lost, imu_bridged, imu_before_rate, imu_rate_hz,
/// battery_percent, battery_mv, temperature_c, firmware, flags, last_seen_ms, reboots, clock_steps,
/// heading: {state: trusted|lost|reestimated, cause: null|gap|reboot, gap_s, age_ms,
/// correction_deg, against}, resting, gyr_rad_s, acc_mps2}], pairs: [{a, b, distance_m, raw_distance_m, quality,
/// age_ms, ranges, accepted, implausible, outliers, rejected}], decode_errors: {code: count},
/// dropped: {uwb_stale_reports, uwb_conflicts, uwb_bad_entries, uwb_rejected_exchanges,
/// uwb_resyncs, pair_predict_refused, frames_skipped}}`: every input the pipeline could not use is in a
/// count here.
pub fn stats_json(s: &PipelineStats) -> String {
    let nodes: Vec<_> = s
        .nodes
        .iter()
        .map(|n| {
            json!({
                "name": n.id.name(),
                "packets": n.imu_packets,
                "lost": n.imu_lost,
                "duplicates": n.duplicates,
                "reordered": n.reordered,
                "uwb_packets": n.uwb_packets,
                "uwb_lost": n.uwb_lost,
                "imu_bridged": n.imu_bridged,
                "imu_before_rate": n.imu_before_rate,
                "imu_rate_hz": n.imu_rate_hz.map(finite),
                "battery_percent": n.status.map(|st| st.battery_percent).filter(|&p| p != 255),
                "battery_mv": n.status.map(|st| st.battery_mv),
                "temperature_c": n.status.map(|st| st.temperature_centi_c as f64 / 100.0),
                "firmware": n.status.map(|st| format!("{}.{}.{}", st.firmware.major, st.firmware.minor, st.firmware.patch)),
                "flags": n.status.map(|st| st.flags.0),
                "last_seen_ms": n.last_heard_s_ago.map(|t| finite(t * 1000.0)),
                "reboots": n.reboots,
                "clock_steps": n.clock_steps,
                "heading": heading_json(n),
                "resting": n.resting,
                "gyr_rad_s": n.latest_gyr_rad_s.map(|v| v.to_array()),
                "acc_mps2": n.latest_acc_mps2.map(|v| v.to_array()),
            })
        })
        .collect();
    let pairs: Vec<_> = s
        .pairs
        .iter()
        .map(|p| {
            json!({
                "a": p.pair.a().name(),
                "b": p.pair.b().name(),
                "distance_m": p.distance_m.map(finite),
                "raw_distance_m": finite(p.raw_distance_m),
                "quality": p.quality,
                "age_ms": p.age_s.map(|t| finite(t * 1000.0)),
                "ranges": p.ranges,
                "accepted": p.counters.accepted,
                "implausible": p.counters.implausible,
                "outliers": p.counters.outliers,
                "rejected": p.counters.rejected,
            })
        })
        .collect();
    let errors: serde_json::Map<String, serde_json::Value> =
        s.decode_errors.iter().map(|(c, n)| ((*c).to_string(), json!(n))).collect();
    let r = s.dropped.ranging;
    let dropped = json!({
        "uwb_stale_reports": r.stale_reports,
        "uwb_conflicts": r.conflicts,
        "uwb_bad_entries": r.bad_entries,
        "uwb_rejected_exchanges": r.rejected_exchanges,
        "uwb_resyncs": r.resyncs,
        "pair_predict_refused": s.dropped.predict_refused,
        "frames_skipped": s.dropped.frames_skipped,
    });
    json!({"nodes": nodes, "pairs": pairs, "decode_errors": errors, "dropped": dropped}).to_string()
}
