# Stage 2 of the full training (train/configs/full.py runs it after stage 1): every model
# continues from IMU only's last stage-1 checkpoint for the same steps, windows and dropout
# masks, so the three differ only by what the distances add, not by a random init's luck.
# The three can also run side by side: --models=uip (etc.) in three shells, then
# `python -m train.smoothing --runs train/runs/refine`.
name = "refine"
models = "uip,no_gcn,imu_only"
init_from = "train/runs/full/imu_only/best.pt"  # the last validated step (full.py: best_by_val = False)
data_dir = "train/data/train"
gcn_prior = True  # UIP's DA-GCN corrects a position estimate: it starts as that estimate (model.warm_start)
geo_steps = 10  # ... which is the LSTM's estimate fitted to the 15 distances (model.Multilateration)
geo_prior_weight = 0.3  # the estimate's initial weight against the distances, learned per leaf
acc_low = 1000.0  # no Eq. 8 gate: the fitted positions are as good in fast motion as in slow (the gate
acc_high = 1001.0  # withheld them in about a fifth of the leaf-frames, where the LSTM is worst)
corr_smoothing = 0.8  # the GCN's correction through a causal low-pass (time constant 4 frames; model.CausalSmoother)
decoder_distances = False  # UIP's distances enter through the position branch only: in the decoder they added jitter
decoder_truth_prob = 0.5  # half the windows' decoders read the true leaf positions plus noise (model.perturbed_truth):
decoder_truth_noise = 0.15  # stage 1's decoder ignored its positions (true ones moved its validation SIP error 0.2 %)
epochs = 1
steps_per_epoch = 900
eval_interval = 900  # validated once, at the end, and that step is the model (best_by_val = False): with a
best_by_val = False  # shared start and a constant rate, picking a step by noisy validation windows would
# add that noise to the comparison (validation draws no random numbers)
lr = 3e-4  # stage 1's rate after its first decay: the decoder has to learn to read positions anew
new_lr_scale = 3.3  # new tensors (the DA-GCN, the multilateration weights) at the paper's 1e-3
lr_decay_epochs = 1000  # constant
limb_ik = 1.0  # every model's hips and shoulders follow its leaf positions in closed form (model.AnalyticLimbs):
# what it buys is in docs/results/pose.md ("What the distances buy")
pose_smoothing_vs = "imu_only"  # then each model's output low-pass: it may spend half its validation accuracy
# gain over IMU only on smoothness (train/smoothing.py)
heading_prob = 0.5  # as full.py
balance_contents = True  # as full.py
pos_l2 = 1.0  # as full.py
