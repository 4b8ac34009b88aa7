# RadGT (thesis Sec. 5.7, Figure 5.11) on the built-in simulated data: QUICK PROFILE.
#
#   python -m radar_pyg.fit --config experiments/radgt.yaml
#
# F_e (Eq. 5.4, 8-dim) -> Feature Alignment Block -> Graph Feature Space Module (three Feature
# Fusion Blocks 8 -> 64 -> 64 -> 128 on the PointSIFT neighbourhoods) -> Transformer module
# (four offset-attention blocks of width 128 on the complete graph of every window, Eq. 5.1-5.4)
# -> MA-Pool -> fully connected (512, 256) -> per-point classes; class-weighted cross-entropy
# (Eq. 5.1, 5.5), batch 4. The FAB design, the head widths and K are this package's
# (radar_pyg.nn.RadGT). The shared pieces below are those of experiments/radar_dgcnn.yaml and
# state their deviations from the thesis protocol (docs/experiments.md); the ablation of
# Table 5.4: experiments/radgt_no_gfsm.yaml, experiments/radgt_no_tsm.yaml (both off is
# experiments/radar_dgcnn.yaml). The thesis protocol: experiments/thesis/radgt_radarscenes.yaml.
seed_everything: 0
run:
  name: radgt
  threads: null               # torch's default (all cores); on a CPU shared with other jobs, 1 can be faster
  test_checkpoint: last       # the cosine schedule's end, as experiments/radar_dgcnn.yaml
trainer: trainer/quick_cpu_half.yaml   # half the steps of quick_cpu.yaml: a step costs ~2x RADAR-DGCNN's
model:
  model:
    class_path: radar_pyg.nn.RadGT
    init_args:
      gfsm: true              # Graph Feature Space Module (with the FAB); false: RADAR-DGCNN's EdgeConvs
      tsm: true               # Transformer module (with MA-Pool); false: RADAR-DGCNN's global max pooling
      gfsm_channels: [64, 64, 128]
      K: 3                    # Chebyshev terms of the Feature Fusion Blocks (the thesis gives no K)
      radius: 1.0             # PointSIFT search radius: the thesis's 1 m (Eq. 5.2)
      attention_channels: 128
      attention_blocks: 4
      attention_graph: complete   # global attention (the thesis's); radius / knn: local
      head_channels: [512, 256]
      dropout: 0.5
      offset_norm: false      # the FAB's EdgeConv with plain Eq. 5.7: offsets at their own scale made RadGT worse
                              # (docs/learning.md, "Offsets at their own scale"); RADAR-DGCNN's EdgeConvs use them
  loss: weighted_ce
  operating_point: val          # STATIC threshold chosen on the validation drives (docs/learning.md)
  optimizer: optim/adam.yaml
  lr_scheduler: optim/cosine.yaml
data: data/sim_default.yaml
config: features/thesis.yaml  # last: sets data.init_args.features on top of the data piece
