# DGCNN baseline (thesis Sec. 5.6, Algorithm 1) on the built-in simulated data: QUICK PROFILE.
#
#   python -m radar_pyg.fit --config experiments/dgcnn.yaml
#
# The thesis architecture with the raw features (x, y, z, rcs, v), EdgeConv widths
# (128, 128, 64), fully connected (512, 256), k = 20 (Wang et al.; the thesis gives none),
# first graph = kNN of the positions, batch 4.
# The shared pieces below state their deviations from the thesis protocol; docs/experiments.md
# explains them and gives the measured time and scores. The exact thesis protocol is
# experiments/thesis/dgcnn_radarscenes.yaml.
seed_everything: 0
run:
  name: dgcnn
  threads: null               # torch's default (all cores); on a CPU shared with other jobs, 1 can be faster
  test_checkpoint: last       # the cosine schedule's end: on the built-in data the best-by-val choice was
                              # 0.009 F1 worse on average (docs/learning.md, "A validation split ...")
trainer: trainer/quick_cpu.yaml
model:
  model:
    class_path: radar_pyg.nn.DGCNN
    init_args:
      k: 20
      conv_channels: [128, 128, 64]
      head_channels: [512, 256]
      dropout: 0.5
      first_graph: knn          # EdgeConv 1 on the kNN graph of the positions (Wang et al.)
      offset_norm: false        # plain Eq. 5.7: with raw features, offsets at their own scale were worse on val
                                # and test (radar_dgcnn.yaml sets it; docs/learning.md, "Offsets at their own scale")
  loss: logit_adjusted          # cross-entropy of z + log(class prior), z evaluated (Menon et al. 2021), instead
                                # of the Eq. 5.1 weights of Eq. 5.5 (docs/learning.md, "The logit-adjusted loss ...")
  operating_point: val          # STATIC threshold chosen on the validation drives (docs/learning.md,
                                # "512 training points"); test applies the last validation's choice
  static_speed_bands: [0.2, 0.5, 1.0, 2.0]  # one threshold per band of each detection's |vr_compensated| (m/s),
                                # chosen together (not in the thesis; same section)
  optimizer: optim/adam.yaml
  lr_scheduler: optim/cosine.yaml
data: data/sim_default.yaml
config: features/raw.yaml     # last: sets data.init_args.features on top of the data piece
