# RadGT's TSM-only row (../radgt_no_gfsm.yaml) on nuScenes radar (../data/nuscenes.yaml) with its
# EdgeConv 1's plain Eq. 5.7 (offset_norm: false), the one change, as experiments/nuscenes/radar_dgcnn.yaml:
# the row's nuScenes figures (docs/results.md) were made with plain Eq. 5.7; offset_norm was not
# measured on nuScenes for this row.
#
#   python -m radar_pyg.fit --config experiments/nuscenes/radgt_no_gfsm.yaml [--data.init_args.root /path/to/nuscenes]
#
# The benchmark runner takes this file for radgt_no_gfsm when its --data is nuScenes (docs/usage.md).
config: ../radgt_no_gfsm.yaml
data: ../data/nuscenes.yaml
model.model.init_args.offset_norm: false  # a dotted key: a nested model: block would replace the method file's whole model
