# The built-in simulated data (sim-default: made on first use), sampled for the quick profile.
# Sets the same keys as data/radarscenes.yaml, so either replaces the other whole.
# Deviations from the thesis protocol (why: docs/experiments.md):
#   - 1024 points per window instead of 3072 (the built-in windows hold ~1200-6300
#     detections; the dropped ones are still scored, by their nearest kept point), and 512
#     per training window (a step about 2x cheaper; the road users of a window, ~100 detections,
#     are kept: the selection drops static-looking points first);
#   - training windows selected by the label-free rule too (train_selection: proxy, as at
#     validation/test) instead of the thesis's "drop static first" by the true label;
#   - no augmentation (Sec. 5.2's noise, applied to the standardised features, is metres of
#     position and half a m/s of Doppler on this data);
#   - validation on the dataset's four validation drives (sequence_17-20, the default of the
#     built-in data), not on a share of the train sequences;
#   - each validation / test window seen through 4 seeded label-free selections, the class
#     probabilities of a detection averaged over them (the thesis: one selection).
class_path: radar_pyg.data.RadarDataModule
init_args:
  root: null                # null: the built-in simulated data (made on first use)
  builtin: sim-default      # which built-in dataset (the nuScenes piece sets sim-nuscenes-default)
  mapping: radarscenes_thesis
  num_points: 1024
  train_num_points: 512     # per training window (val / test: num_points); docs/learning.md, "512 training points"
  train_selection: proxy    # label-free, as at validation/test
  eval_draws: 4             # val / test: 4 selections of 1024 per window, probabilities averaged
                            # (docs/learning.md, "Several draws of each evaluation window")
  batch_size: 4
  num_workers: 0            # load in the training process: 250 instead of 330 ms a step on 2 cores, where
                            # worker processes compete with the two compute threads (docs/learning.md)
  in_memory: true           # the 720 training windows read from the cache once, not every epoch: the same
                            # batches bit for bit, the main job 8 % faster (docs/experiments.md)
  augment: false            # Sec. 5.2's N(0, 0.3) on standardised x is ~5 m and 0.46 m/s here: it
                            # cost 0.04-0.09 F1-macro (docs/learning.md); the thesis configs keep it
