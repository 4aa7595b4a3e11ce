# Stage 2 of the full training (train/configs/full.py runs it after stage 1): every model
# continues from IMU only's best checkpoint for the same steps, windows and dropout masks,
# so the three differ only by what the distances add, not by a random init's luck
# (from scratch, the spread between kinds was as large as their differences: pose.md).
name = "refine"
models = "uip,no_gcn,imu_only"
init_from = "train/runs/full/imu_only/best.pt"
data_dir = "train/data/train"
gcn_prior = True  # UIP's DA-GCN corrects the LSTM estimate: it starts as IMU only (model.warm_start)
corr_smoothing = 0.8  # ... through a causal low-pass (time constant 4 frames, 67 ms; model.CausalSmoother)
decoder_distances = False  # UIP's distances enter through the DA-GCN only: in the decoder they added jitter
epochs = 2  # 1,800 steps: at 900 UIP's leaf error was still falling (IMU only's was flat); 900 more took
# 1 % off every model's SIP and position errors and left their differences as they were (pose.md)
steps_per_epoch = 900
eval_interval = 1800  # validated once, at the end, and that step is the model (best_by_val = False): with a
best_by_val = False  # shared start and a constant rate, picking a step by 128 noisy validation windows would
# add that noise to the comparison (validation draws no random numbers)
lr = 1.1e-4  # stage 1's last rate: 1e-3 x 0.33^2
new_lr_scale = 10.0  # the DA-GCN is new: it trains at the paper's 1e-3
lr_decay_epochs = 1000  # constant
pose_smoothing_vs = "imu_only"  # then each model's output low-pass: it may spend half its validation accuracy
# gain over IMU only on smoothness (train/smoothing.py)
heading_prob = 0.5  # as full.py
pos_l2 = 1.0  # as full.py
