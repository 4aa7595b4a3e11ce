"""The model card says where the shipped model beats its IMU-only baseline and where not."""

import json
from pathlib import Path

from train import report
from train.report import render_card

SIDECAR = {"params": 1000, "fps": 60, "opset": 18, "git": "abc", "model_args": {"gcn_prior": True}}


def result(uip: dict, imu: dict) -> dict:
    base = {"angle_err_deg": 20.0, "trans_err_2m_m": 1.0, "frames": 100}
    return {"models": {"uip": {**base, **uip}, "imu_only": {**base, **imu}}}


def test_card_names_the_metrics_uip_loses_on(tmp_path: Path):
    card = render_card(result({"sip_err_deg": 25.0, "pos_err_cm": 12.0, "jitter_km_s3": 0.30},
                              {"sip_err_deg": 26.0, "pos_err_cm": 11.0, "jitter_km_s3": 0.32}), tmp_path, SIDECAR)
    assert "does **not** beat the IMU-only baseline on position error (it does on SIP error and jitter)" in card
    assert "corrects the LSTM's positions" in card


def test_card_says_when_uip_beats_the_baseline_everywhere(tmp_path: Path):
    card = render_card(result({"sip_err_deg": 25.0, "pos_err_cm": 10.0, "jitter_km_s3": 0.30},
                              {"sip_err_deg": 26.0, "pos_err_cm": 11.0, "jitter_km_s3": 0.32}), tmp_path, SIDECAR)
    assert "It beats the IMU-only baseline on SIP error, position error and jitter" in card
    assert "does **not**" not in card


def clips(values: list[float], frames: int = 50) -> dict:
    return {"per_clip": [{"pos_err_cm": [v * frames, frames]} for v in values]}


def test_paired_interval_resamples_the_same_clips_for_both():
    """Same figures: no change at all. Every clip 10 % better: -10 % whatever the draw.
    Better on some clips, worse on others: an interval around the overall change, that
    spans zero here. No per-clip figures: no interval."""
    from train.report import paired_interval
    base = [10.0, 12.0, 9.0, 14.0, 11.0, 10.5]
    assert paired_interval(clips(base), clips(base), "pos_err_cm") == (0.0, 0.0)
    lo, hi = paired_interval(clips([0.9 * v for v in base]), clips(base), "pos_err_cm")
    assert abs(lo + 10.0) < 1e-9 and abs(hi + 10.0) < 1e-9
    mixed = [v * f for v, f in zip(base, [0.8, 1.2, 0.9, 1.1, 0.85, 1.15])]
    lo, hi = paired_interval(clips(mixed), clips(base), "pos_err_cm")
    point = 100.0 * (sum(mixed) / sum(base) - 1.0)
    assert lo < point < hi and lo < 0.0 < hi
    assert paired_interval({}, clips(base), "pos_err_cm") is None


def test_translation_section_per_content_and_sources():
    """Per-content translation for every model, a dash where a content has no window that
    long, and UIP's rows with one input true."""
    from train.report import translation_section
    groups = {"cmu:01": {"trans_err_2m_m": 0.9, "trans_err_5m_m": 1.5}, "bandai:bow": {"trans_err_2m_m": 0.4, "trans_err_5m_m": None}}
    models = {"uip": {"groups": groups, "translation_sources": {"predicted": {"trans_err_2m_m": 0.9, "trans_err_5m_m": 1.5},
                                                               "true_contacts": {"trans_err_2m_m": 0.7, "trans_err_5m_m": 1.3}}},
              "imu_only": {"groups": groups}}
    text = "\n".join(translation_section(models))
    assert "| cmu:01 | 0.90 / 1.50 | 0.90 / 1.50 |" in text
    assert "| bandai:bow | 0.40 / — | 0.40 / — |" in text
    assert "| true foot contacts | 0.700 | 1.300 |" in text
    assert translation_section({"uip": {"groups": {"cmu:01": {"sip_err_deg": 20.0}}}}) == []


def test_smoothing_section_gives_both_low_passes(tmp_path: Path):
    """The output low-pass table per model, and UIP's leaf-correction low-pass with the
    validation figures its rule walked (smoothing.json, `leaf`)."""
    fig = lambda sip, pos, jit: {"sip_err_deg": sip, "pos_err_cm": pos, "jitter_km_s3": jit}  # noqa: E731
    rule = {"chosen": 0.3, "validation_clips": 4, "validation_frames": 1000,
            "tried": {"0.0": fig(15.7, 5.9, 0.83), "0.3": fig(15.9, 6.0, 0.5)},
            "leaf": {"chosen": 0.8, "tried": {"0.0": fig(15.8, 5.94, 2.8), "0.8": fig(15.7, 5.92, 0.83)}}}
    (tmp_path / "uip").mkdir()
    (tmp_path / "uip" / "smoothing.json").write_text(json.dumps(rule))
    text = "\n".join(report.smoothing_section({}, tmp_path))
    assert "| UIP (ours) | 0.30 | 15.700 → 15.900 | 5.900 → 6.000 | 0.8300 → 0.5000 |" in text
    assert "Factor 0.80, no output low-pass: SIP 15.800 → 15.700°, position 5.940 → 5.920 cm, jitter 2.8000 → 0.8300" in text
