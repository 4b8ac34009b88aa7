# F_e (thesis Eq. 5.4) plus the spatial spread of each detection's 1 m radius-graph neighbourhood
# (radar_pyg.transforms.NeighbourhoodSpread): 9 columns. NOT the thesis's feature vector: a
# diagnosis of what RADAR-DGCNN's max aggregation does not build from F_e (docs/learning.md,
# "F_e plus the neighbourhood's spread"). Put it after a method file:
#   python -m radar_pyg.fit --config experiments/radar_dgcnn.yaml --config experiments/features/thesis_spread.yaml
data:
  init_args:
    features: [pos_x, pos_y, pos_z, rcs, v, deg, gft_rcs, gft_v, spread]
