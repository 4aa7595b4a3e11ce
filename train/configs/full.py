# The full training, one command for everything:
#   python -m train.train --config train/configs/full.py
# Stage 1 (this file): IMU only from scratch. Stage 2 (`then`, train/configs/refine.py): UIP,
# w/o DA-GCN and IMU only all continue from stage 1's last checkpoint, so the three differ
# only by what the distances add. Sized for <= 3 h on the 2-core dev CPU (train/README.md
# has the timing): stage 1 55 min (the epoch length is shrunk to fit if the machine is
# slower), stage 2 three models of 900 steps (~15-20 min each), then their output low-pass (~2 min).
name = "full"
models = "imu_only"
then = "train/configs/refine.py"
data_dir = "train/data/train"
epochs = 12  # ~1 pass over ~0.8 M frames each when the machine is free; fewer, shorter ones if not
lr_decay_epochs = 4  # x0.33 at epochs 4 and 8 (the paper's 20 epochs scaled to this budget)
time_budget_min = 55
heading_prob = 0.5  # half the windows: nodes' headings off by up to 15 deg, drifting up to 0.5 deg/s (train.py)
best_by_val = False  # best.pt is the last validated step: with validation by whole groups its total loss is
# dominated by the root-velocity term of a few held-out motions and bottomed out in epoch 2 while the pose kept improving
balance_contents = True  # each content's share of the windows capped at the median content's (shards.content_shares)
decoder_truth_prob = 0.5  # half the windows' decoders read the true leaf positions plus noise (model.perturbed_truth)
# from the start: trained on the LSTM's estimates alone, the decoder learns to ignore positions, which 900 steps of
# stage 2 did not undo (docs/results/pose.md, "What the distances buy")
pos_l2 = 1.0  # L2 on the branch positions beside Eq. 9: its cosine fixes only their direction, and lambda * L1 of
# the distances was too weak a scale signal for the per-frame GCN in this budget (fused leaf error 0.30 against the
# LSTM-only models' 0.13 head-pelvis units after 475 steps, 2026-12-19)
