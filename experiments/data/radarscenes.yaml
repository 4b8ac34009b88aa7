# The real RadarScenes data, sampled as in the thesis protocol (Sec. 5.2, 5.6.6.1): 3072 points
# per 500 ms window, batch 4, N(0, 0.3) noise and unif(0.8, 1.25) scaling for training.
# Give your copy with --data.init_args.root /path/to/RadarScenes.
class_path: radar_pyg.data.RadarDataModule
init_args:
  root: data/RadarScenes     # the RadarScenes folder holding data/ (give yours with --data.init_args.root)
  num_points: 3072
  train_num_points: null    # training windows as large as the others
  train_selection: label    # the thesis's "drop static first" for training windows
  eval_draws: 1             # one selection of each val / test window (Sec. 5.1)
  batch_size: 4
  augment: true             # N(0, 0.3) noise and unif(0.8, 1.25) scaling (Sec. 5.2)
  num_workers: 2
  in_memory: false          # read at every access (the full RadarScenes: tens of thousands of windows)
  mapping: radarscenes_thesis
