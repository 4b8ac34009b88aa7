# RADAR-DGCNN (thesis Sec. 5.6, Algorithm 1) on the built-in simulated data: QUICK PROFILE.
#
#   python -m radar_pyg.fit --config experiments/radar_dgcnn.yaml
#
# The thesis architecture and features: F_e (Eq. 5.4, 8-dim), EdgeConv widths (128, 128, 64),
# fully connected (512, 256), k = 20 (Wang et al.; the thesis gives none), first graph = the
# 1 m radius graph, batch 4. The shared pieces
# below state their deviations from the thesis protocol; docs/experiments.md explains them
# and gives the measured time and scores. The exact thesis protocol is
# experiments/thesis/radar_dgcnn_radarscenes.yaml. Swap a piece on the command line, e.g.
# --trainer experiments/trainer/thesis.yaml or --trainer.max_epochs 3 (docs/usage.md).
seed_everything: 0
run:
  name: radar_dgcnn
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
      first_graph: radius       # EdgeConv 1 on the 1 m radius graph (Eq. 5.2)
      offset_norm: true         # EdgeConv 1's offsets p_j - p_i at their own scale (a reparameterisation
                                # of Eq. 5.7, not in the thesis; docs/learning.md, "Offsets at their own scale")
  loss: logit_adjusted          # cross-entropy of z + log(class prior), z evaluated (Menon et al. 2021), instead
                                # of the Eq. 5.1 weights of Eq. 5.5 (docs/learning.md, "The logit-adjusted loss ...")
  operating_point: val          # STATIC threshold chosen on the validation drives (docs/learning.md,
                                # "512 training points"); test applies the last validation's choice
  static_speed_bands: [0.2, 0.5, 1.0, 2.0]  # one threshold per band of each detection's |vr_compensated| (m/s),
                                # chosen together (not in the thesis; same section)
  optimizer: optim/adam.yaml
  lr_scheduler: optim/cosine.yaml
data: data/sim_default.yaml
config: features/thesis.yaml  # last: sets data.init_args.features on top of the data piece
