# RADAR-DGCNN (thesis Sec. 5.6, Algorithm 1) on the built-in simulated data: QUICK PROFILE.
#
#   python -m radar_pyg.fit --config experiments/radar_dgcnn.yaml
#
# The thesis architecture and features: F_e (Eq. 5.4, 8-dim), EdgeConv widths
# (128, 128, 64), fully connected (512, 256), k = 20 (Wang et al.; the thesis gives
# none), first graph = the 1 m radius graph, class-weighted cross-entropy
# (Eq. 5.1, 5.5), batch 4.
# Deviations from the thesis protocol, so that the command finishes in <= 10 minutes on a
# 2-core CPU (simulating and processing the built-in data on first use included):
#   - 1024 points per window instead of 3072 (the built-in windows hold ~1200-6300
#     detections; the dropped ones are still scored, by their nearest kept point);
#   - training windows selected by the label-free rule too (train_selection: proxy, as
#     at validation/test) instead of the thesis's "drop static first" by the true label:
#     with the label rule the model never sees the static detections that look moving
#     (|vr_compensated| >= 0.2 m/s: noise, ghosts), which the label-free test selection
#     keeps, and test F1-macro fell from 0.41 to 0.26 (runs below, commit 4eeec0a);
#   - Adam lr 1e-3 with a cosine schedule over 12 epochs instead of SGD lr 1e-4 momentum
#     0.9 (SGD at 1e-4 barely moves in the ~700 steps this budget allows);
#   - 12 epochs of 60 batches (240 of the 660 training windows each, reshuffled) instead
#     of 30 full epochs.
# Measured here (2-core CPU, nothing else running, fresh clone, 2026-12-12): radar_dgcnn.yaml
# from an empty data cache (simulating and processing sim-default included) 7 min 24 s,
# test F1-macro 0.400 (precision 0.557, recall 0.421) on the 4 simulated validation
# sequences (779,493 detections), against 0.313 for the per-point baseline and 0.539 for
# the neighbourhood baseline of docs/difficulty.md. The same seed gave 0.411 at commit
# 4eeec0a, whose only numerical difference is the float summation order of the EdgeConv
# BatchNorm statistics (blocks of 64 instead of 8 MiB): rounding alone moves this short
# run by ~0.01. At 4eeec0a, with train_selection: label and 8 epochs without schedule:
# test F1 0.260.
# The exact thesis protocol (SGD lr 1e-4, momentum 0.9, 30 epochs, 3072 points) is
# experiments/thesis/radar_dgcnn_radarscenes.yaml (real RadarScenes, a GPU advised).
seed_everything: 0
run:
  name: radar_dgcnn
  threads: null               # torch's default (all cores); on a CPU shared with other jobs, 1 can be faster
trainer:
  accelerator: auto
  max_epochs: 12
  limit_train_batches: 60     # 240 of the 660 training windows per epoch (reshuffled every epoch)
  log_every_n_steps: 10
model:
  model:
    class_path: radar_pyg.nn.DGCNN
    init_args:
      k: 20
      conv_channels: [128, 128, 64]
      head_channels: [512, 256]
      dropout: 0.5
      first_graph: radius       # EdgeConv 1 on the 1 m radius graph (Eq. 5.2)
  loss: weighted_ce
  optimizer:
    class_path: torch.optim.Adam
    init_args:
      lr: 1.0e-3
  lr_scheduler:
    class_path: torch.optim.lr_scheduler.CosineAnnealingLR
    init_args:
      T_max: 12                 # = trainer.max_epochs
data:
  class_path: radar_pyg.data.RadarDataModule
  init_args:
    root: null                # null: the built-in simulated data (made on first use)
    mapping: radarscenes_thesis
    num_points: 1024
    train_selection: proxy    # label-free, as at validation/test (see the header)
    features: thesis          # F_e = (x, y, z, rcs, v, deg, GFT[rcs], GFT[v]), Eq. 5.4
    batch_size: 4
    num_workers: 2
