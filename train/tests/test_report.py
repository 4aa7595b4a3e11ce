"""The model card says where the shipped model beats its IMU-only baseline and where not."""

from pathlib import Path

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
