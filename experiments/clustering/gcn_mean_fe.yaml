# GCN cluster classifier on mean(F_e) (the mean of Eq. 5.4's 8 point features over the cluster) (thesis Table 8 "GCN, mean(F_e)"):
# a graph per DBSCAN cluster (its detections as nodes, F_e beside the cluster's vector; graph:
# detections, chosen on the validation drives, docs/clustering.md; graph: clusters = a graph
# of a window's clusters), GCNConv x 2 (radar_pyg/clustering/gcn.py), weighted cross-entropy
# with Eq. 5.1 weights of the train clusters, the quick profile. results.json: "test" per
# detection, "per_cluster" Table 8's, "validation" both on the validation drives.
#
#   python -m radar_pyg.fit --config experiments/clustering/gcn_mean_fe.yaml [--run.threads 1]
seed_everything: 0
run:
  name: gcn_mean_fe
  test_checkpoint: last
trainer: ../trainer/quick_cpu.yaml
model:
  model:
    class_path: radar_pyg.clustering.gcn.ClusterGCN
    init_args:
      hidden: 64
      layers: 2
      dropout: 0.5
  loss: weighted_ce
  optimizer: ../optim/adam.yaml
  lr_scheduler: ../optim/cosine.yaml
data:
  class_path: radar_pyg.clustering.datamodule.ClusterDataModule
  init_args:
    windows: ../data/sim_default.yaml
    clustering: ../dbscan/default.yaml
    feature: mean_fe
    graph: detections          # a graph per cluster: the better reading on the validation drives (docs/clustering.md)
    batch_size: 4               # windows per step (~30 clusters each), as the point-wise models
    num_workers: 2              # loader processes, stated: the CLI's default data class (RadarDataModule) has 2,
                                # which jsonargparse carries over to this class today and from v5 will not
