# The quick profile: <= 10 minutes on a 2-core CPU (docs/experiments.md), instead of the
# thesis's 30 full epochs: 12 epochs of 60 batches (240 of the 720 training windows each).
accelerator: auto
max_epochs: 12
limit_train_batches: 60     # 240 of the 720 training windows per epoch (reshuffled every epoch)
check_val_every_n_epoch: 6  # the four validation drives (240 windows, ~17 s) after epochs 6 and 12: the
                            # last checkpoint is tested (docs/learning.md), validation only reports
log_every_n_steps: 10
