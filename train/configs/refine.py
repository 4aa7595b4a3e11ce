# Stage 2 of the full training: every model continues from IMU only's best checkpoint of
# train/configs/full.py for the same number of steps at that run's final learning rate, so
# the three differ only by what the distances add (not by a random init's luck).
#   python -m train.train --config train/configs/full.py --models=imu_only   # stage 1
#   python -m train.train --config train/configs/refine.py                   # stage 2
name = "refine"
models = "uip,no_gcn,imu_only"
init_from = "train/runs/full/imu_only/best.pt"
data_dir = "train/data/train"
gcn_prior = True  # UIP's DA-GCN corrects the LSTM estimate: it starts as IMU only (model.warm_start)
epochs = 1
steps_per_epoch = 900
eval_interval = 150
lr = 1.1e-4  # full.py's last rate: 1e-3 x 0.33^2
lr_decay_epochs = 1000  # constant
heading_prob = 0.5  # as full.py
pos_l2 = 1.0  # as full.py
