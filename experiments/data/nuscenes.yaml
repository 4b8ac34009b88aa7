# nuScenes radar (thesis Sec. 5.1, Table 5.1/5.3 left half): 4 classes (Table A.2: Vehicle,
# Pedestrian, Cycle, None), 625 points per 500 ms window, one window per key frame, the
# official scene splits (train -> train/val, val -> test; v1.0-mini: mini_train / mini_val).
# Sets the keys of data/sim_default.yaml and data/radarscenes.yaml (plus builtin, version and
# the reader's options), so it replaces either whole:
#
#   python -m radar_pyg.fit --config experiments/radar_dgcnn.yaml --data experiments/data/nuscenes.yaml
#
# trains on the built-in simulated nuScenes dataroot sim-nuscenes-default (made on first
# use); give your copy with --data.init_args.root /path/to/nuscenes (the folder holding
# v1.0-*/, samples/, sweeps/; --data.init_args.version v1.0-mini when it holds several).
# Deviation from the thesis protocol, as in data/sim_default.yaml: training windows are
# selected by the label-free rule too (train_selection: proxy), not by the true label.
class_path: radar_pyg.data.RadarDataModule
init_args:
  root: null                # null: the built-in simulated nuScenes dataroot below
  builtin: sim-nuscenes-default
  version: null             # the dataroot's only version folder
  window_ms: 500            # T: the sweeps of the 500 ms before each key frame (thesis Sec. 5.1)
  nuscenes:                 # the reader's options (radar_pyg.data.nuscenes_dataset.NuScenesOptions)
    filters: default        # the devkit's default_filters(): invalid_state 0, dyn_prop 0-6, ambig_state 3;
                            # none: every point (disable_filters())
    invalid_states: null    # a list replaces that filter's kept values,
    dynprop_states: null    # e.g. dynprop_states: [0, 2, 6] keeps the moving points only
    ambig_states: null
    box_scale: 1.2          # labels: the boxes' w, l, h grown by 20 % (the devkit's wlh_factor)
    reference_channel: RADAR_FRONT  # the radar whose key frame times and places a window
  mapping: nuscenes_thesis
  num_points: 625
  train_num_points: null    # training windows as large as the others
  train_selection: proxy    # label-free, as at validation/test
  eval_draws: 1             # one selection of each val / test window (a method file's 4 is for sim-default:
                            # docs/learning.md; docs/results.md's nuScenes figures are of one)
  batch_size: 4
  num_workers: 2
  in_memory: false          # read at every access (nuScenes trainval: ~3.4 x 10^4 windows)
  augment: true             # N(0, 0.3) noise and unif(0.8, 1.25) scaling (Sec. 5.2)
