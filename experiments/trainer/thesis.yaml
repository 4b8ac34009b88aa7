# The thesis protocol (Sec. 5.6.6.1): 30 full epochs. A GPU advised: on a 2-core CPU one step
# of 4 windows of 3072 points takes ~5 s (one thread), i.e. hours per epoch of RadarScenes.
accelerator: auto          # a GPU when there is one
max_epochs: 30
limit_train_batches: null  # every training window, every epoch
log_every_n_steps: 50
check_val_every_n_epoch: 1  # validation after every epoch (the F1-per-epoch curves of thesis Figs. 5.7-5.8)
