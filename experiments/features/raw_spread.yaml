# The raw features (x, y, z, rcs, v) of Table 5.1 plus the spread of each detection's 1 m
# neighbourhood (NeighbourhoodSpread): not a vector of the thesis. The diagnosis of
# docs/learning.md ("F_e plus the neighbourhood's spread") made on the DGCNN baseline, so F_e
# against raw features is compared with the spread on both sides.
data:
  init_args:
    features: [pos_x, pos_y, pos_z, rcs, v, spread]
