# The longer CPU profile: 3x the quick profile's optimiser steps (72 epochs of 60 batches,
# 4320 steps; cosine over the 72 epochs), validation on the four validation drives every 8th
# epoch. Its measured times and scores: docs/learning.md, "The longer profile":
#   python -m radar_pyg.fit --config experiments/radar_dgcnn.yaml --trainer experiments/trainer/long_cpu.yaml
accelerator: auto
max_epochs: 72
limit_train_batches: 60     # 240 of the 720 training windows per epoch (reshuffled every epoch)
check_val_every_n_epoch: 8
log_every_n_steps: 10
