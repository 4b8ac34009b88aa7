# The longer CPU profile: 3x the quick profile's optimiser steps (36 epochs of 60 batches;
# cosine over the 36 epochs), validation on the four validation drives every 2nd epoch.
# About 30-45 minutes on a 2-core CPU (docs/learning.md, "The longer profile"):
#   python -m radar_pyg.fit --config experiments/radar_dgcnn.yaml --trainer experiments/trainer/long_cpu.yaml
accelerator: auto
max_epochs: 36
limit_train_batches: 60     # 240 of the 720 training windows per epoch (reshuffled every epoch)
check_val_every_n_epoch: 2
log_every_n_steps: 10
