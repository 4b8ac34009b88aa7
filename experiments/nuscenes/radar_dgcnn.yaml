# RADAR-DGCNN's quick profile (../radar_dgcnn.yaml) on nuScenes radar (../data/nuscenes.yaml) with
# the loss and STATIC decision its nuScenes rows were measured with (the last two keys) and
# EdgeConv 1's plain Eq. 5.7 (offset_norm: false): on the built-in simulated
# nuScenes data the offsets at their own scale, which lift the model on sim-default, cost
# 0.022 +- 0.018 F1-macro over 3 seeds (docs/learning.md, "Offsets at their own scale"); the
# nuScenes tables of docs/results.md were made with plain Eq. 5.7.
#
#   python -m radar_pyg.fit --config experiments/nuscenes/radar_dgcnn.yaml [--data.init_args.root /path/to/nuscenes]
#
# The benchmark runner takes this file for radar_dgcnn when its --data is nuScenes (docs/usage.md).
config: ../radar_dgcnn.yaml
data: ../data/nuscenes.yaml
model.model.init_args.offset_norm: false  # a dotted key: a nested model: block would replace the method file's whole model
model.loss: weighted_ce   # the nuScenes rows were measured with Eq. 5.1 + 5.5 and one STATIC threshold; the
model.static_speed_bands: null  # quick profile's logit-adjusted loss and Doppler bands are not measured here yet
